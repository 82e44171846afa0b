"""``fc-bag``: inspect, recover, export and play rosbag2 MCAP bags.

    fc-bag info BAG
    fc-bag recover BAG [--no-backup]
    fc-bag export BAG --out DIR [--force]
    fc-bag play BAG [--rate R] [--topics ...] [--start-offset-s S] [...]

BAG is a bag directory or an ``.mcap`` file. Exit status: 0 on success, 2 on
bad input (not a bag, corrupt or unrecoverable, refused overwrite) with a
one-line ``fc-bag: error: ...`` on stderr.
"""

import argparse
import sys
from datetime import UTC, datetime

from fc_bag.export import export
from fc_bag.player import add_arguments, play
from fc_bag.reader import Bag, BagError
from fc_bag.recover import recover


def _info(args):
    info = Bag(args.bag).info
    start = "-" if info.start_ns is None else datetime.fromtimestamp(
        info.start_ns / 1e9, tz=UTC).isoformat(timespec="milliseconds")
    state = "yes (footer and summary)" if info.complete else (
        f"no (no footer; readable up to {info.stop_reason or 'end of file'}; "
        "run fc-bag recover)")
    print(f"file:      {info.mcap_path}")
    print(f"complete:  {state}")
    print(f"messages:  {info.message_count}")
    print(f"duration:  {info.duration_ns / 1e9:.3f} s")
    print(f"start:     {start} ({info.start_ns if info.start_ns is not None else '-'} ns)")
    width = max((len(n) for n in info.topics), default=0)
    for name, topic in sorted(info.topics.items()):
        print(f"topic:     {name:<{width}}  {topic.type}  {topic.message_count} msgs  "
              f"{topic.serialization_format}")
    return 0


def _recover(args):
    print(recover(args.bag, backup=not args.no_backup).line())
    return 0


def _export(args):
    report = export(args.bag, args.out, force=args.force)
    print(f"wrote {len(report.files)} files to {args.out}")
    for topic, reason in sorted(report.skipped.items()):
        print(f"skipped {topic}: {reason}")
    return 0


def _play(args):
    stats = play(args)
    print(f"played {stats.messages} messages in {stats.wall_s:.3f} s "
          f"({stats.rate_msgs_per_s:.0f} msgs/s)")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line and exit status 2."""

    def error(self, message):
        print(f"fc-bag: error: {message}", file=sys.stderr)
        sys.exit(2)


def _parser():
    parser = _Parser(prog="fc-bag", description="rosbag2 MCAP bag tools")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    info = sub.add_parser("info", help="topics, counts, duration, completeness")
    info.add_argument("bag")
    info.set_defaults(run=_info)
    recover_cmd = sub.add_parser("recover", help="rebuild the index/summary of a crashed bag")
    recover_cmd.add_argument("bag")
    recover_cmd.add_argument("--no-backup", action="store_true", help="do not keep <file>.bak")
    recover_cmd.set_defaults(run=_recover)
    export_cmd = sub.add_parser("export", help="CSV per topic and standard plots")
    export_cmd.add_argument("bag")
    export_cmd.add_argument("--out", required=True)
    export_cmd.add_argument("--force", action="store_true", help="write into a non-empty --out")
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
    except (BagError, ValueError, ImportError, AttributeError, OSError) as err:
        print(f"fc-bag: error: {str(err).splitlines()[0] if str(err) else type(err).__name__}",
              file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
