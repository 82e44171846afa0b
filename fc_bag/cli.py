"""``fc-bag``: inspect, recover, export and play rosbag2 MCAP bags.

    fc-bag info BAG
    fc-bag recover BAG [--no-backup]
    fc-bag export BAG --out DIR [--force] [--allow-partial]
    fc-bag play BAG [--rate R] [--topics ...] [--start-offset-s S] [--allow-partial] [...]

BAG is a bag directory (one or more ``.mcap`` files: a split bag, or one a
respawned recorder continued) or an ``.mcap`` file; every command reads every
file of it and checks every CRC, and ``info`` prints a line per file, then
totals. Each incomplete file (a crash, a full disk) and a bad
``metadata.yaml`` give one ``fc-bag: warning: ...`` line each on stderr, and
export and play use the readable part. A corrupt file (a chunk failing its CRC check, or an
unparsable record) is an error naming the file, the offset and what is still
readable, unless ``--allow-partial`` (export, play) makes it a warning and
uses the intact chunks; ``info`` prints its report first.

Exit status: 0 on success; 1 for a corrupt file (without ``--allow-partial``);
2 on bad input (not a bag, nothing readable, unrecoverable, refused
overwrite, a failed write). Errors are one ``fc-bag: error: ...`` line on stderr.
"""

import argparse
import os
import sys
from datetime import UTC, datetime

from fc_bag.export import export
from fc_bag.player import add_arguments, play, report
from fc_bag.reader import Bag, BagError, CorruptBagError
from fc_bag.recover import recover


def _warn(line):
    print(f"fc-bag: warning: {line}", file=sys.stderr)


def _file_line(f):
    """One line for a file of the bag: counts, log-time span, completeness, CRCs."""
    span = "-" if f.start_ns is None else f"{f.start_ns / 1e9:.3f}-{f.end_ns / 1e9:.3f} s"
    state = "complete" if f.complete else f"incomplete (readable up to {f.stop})"
    crc = (f"CORRUPT ({len(f.damage)} corrupt parts)" if f.corrupt
           else f"CRC of {f.chunk_count} chunks ok")
    return f"{f.mcap_path}  {f.message_count} msgs  {f.chunk_count} chunks  {span}  {state}  {crc}"


def _info(args):
    info = Bag(args.bag).info
    start = "-" if info.start_ns is None else datetime.fromtimestamp(
        info.start_ns / 1e9, tz=UTC).isoformat(timespec="milliseconds")
    cut = [f for f in info.files if not f.complete]
    every = " in every file" if len(info.files) > 1 else ""
    state = f"yes (footer and summary{every})" if info.complete else "no ({}; run fc-bag recover)".format(
        "; ".join(f"{f.mcap_path.name}: no footer; readable up to {f.stop}" for f in cut))
    integrity = ("CORRUPT: " + "; ".join(f"{f.mcap_path.name}: {d.line()}" for f in info.files
                                         for d in f.damage) if info.corrupt
                 else f"ok (CRC of all {info.chunk_count} chunks checked)")
    if info.bag_dir is not None:
        print(f"bag:       {info.bag_dir} ({len(info.files)} "
              f"{'file' if len(info.files) == 1 else 'files'})")
    for f in info.files:
        print(f"file:      {_file_line(f)}")
    print(f"complete:  {state}")
    print(f"integrity: {integrity}")
    print(f"metadata:  {info.metadata_problem or ('ok' if info.bag_dir else '- (bare .mcap)')}")
    print(f"readable:  {info.readable()}")
    print(f"messages:  {info.message_count}")
    print(f"duration:  {info.duration_ns / 1e9:.3f} s")
    print(f"start:     {start} ({info.start_ns if info.start_ns is not None else '-'} ns)")
    width = max((len(n) for n in info.topics), default=0)
    for name, topic in sorted(info.topics.items()):
        print(f"topic:     {name:<{width}}  {topic.type}  {topic.message_count} msgs  "
              f"{topic.serialization_format}")
    if info.corrupt:
        raise CorruptBagError(f"{info.corruption()}; fc-bag recover rebuilds the file without "
                              "the damage")
    return 0


def _recover(args):
    print(recover(args.bag, backup=not args.no_backup).line())
    return 0


def _export(args):
    report = export(args.bag, args.out, force=args.force, allow_partial=args.allow_partial)
    for line in report.warnings:
        _warn(line)
    print(f"wrote {len(report.files)} files to {args.out}")
    for topic, reason in sorted(report.skipped.items()):
        print(f"skipped {topic}: {reason}")
    return 0


def _play(args):
    report(play(args, warn=_warn), warn=_warn)
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit status 2."""

    def error(self, message):
        print(f"fc-bag: error: {message}", file=sys.stderr)
        sys.exit(2)


def _parser():
    parser = _Parser(prog="fc-bag", description="rosbag2 MCAP bag tools")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    info = sub.add_parser("info", help="topics, counts, duration, completeness, integrity")
    info.add_argument("bag")
    info.set_defaults(run=_info)
    recover_cmd = sub.add_parser(
        "recover", help="rebuild a crashed or corrupt bag, or its bad metadata.yaml")
    recover_cmd.add_argument("bag")
    recover_cmd.add_argument("--no-backup", action="store_true", help="do not keep <file>.bak")
    recover_cmd.set_defaults(run=_recover)
    export_cmd = sub.add_parser("export", help="CSV per topic and standard plots")
    export_cmd.add_argument("bag")
    export_cmd.add_argument("--out", required=True)
    export_cmd.add_argument("--force", action="store_true", help="write into a non-empty --out")
    export_cmd.add_argument("--allow-partial", action="store_true",
                            help="export the intact chunks of a corrupt bag")
    export_cmd.set_defaults(run=_export)
    play = sub.add_parser("play", help="republish with a regenerated /clock")
    add_arguments(play)
    play.set_defaults(run=_play)
    return parser


def main(argv=None):
    """Entry point of ``fc-bag``; returns the exit status."""
    args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    try:
        return args.run(args)
    except BrokenPipeError:  # the reader went away (`fc-bag info ... | head`): stop quietly, like cat
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except (BagError, ValueError, ImportError, AttributeError, OSError) as err:
        print(f"fc-bag: error: {str(err).splitlines()[0] if str(err) else type(err).__name__}",
              file=sys.stderr)
        return 1 if isinstance(err, CorruptBagError) else 2


if __name__ == "__main__":
    sys.exit(main())
