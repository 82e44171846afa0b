from fc_native import choose

choose(__name__, __path__)  # its compiled modules, or their source (fc_native)
