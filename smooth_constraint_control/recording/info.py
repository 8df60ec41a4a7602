"""The bag command line: ``info`` (like ``ros2 bag info``) and ``reindex`` (:mod:`.recovery`).

    python -m smooth_constraint_control.recording.info info <bag>
    python -m smooth_constraint_control.recording.info reindex <bag> [--no-rewrite]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from .metadata import BagError, read_metadata_yaml
from .recovery import check_bag, recovery_hint, reindex

def summary(bag_dir: Path | str) -> str:
    """A short text like ``ros2 bag info``: files, duration, counts per topic and type; BagError
    if a file is empty, truncated or damaged, or holds fewer messages than the metadata says."""
    info = read_metadata_yaml(Path(bag_dir))
    found = sum(len(s.messages) for s in check_bag(bag_dir))
    if found != info["message_count"]:
        raise BagError(f"{bag_dir}: metadata.yaml says {info['message_count']} messages, the MCAP "
                       f"holds {found}; {recovery_hint(bag_dir)}")
    lines = [f"bag: {bag_dir}",
             f"version: {info['version']}  storage: {info['storage_identifier']}",
             f"files: {', '.join(info['relative_file_paths'])}",
             f"duration: {info['duration']['nanoseconds'] * 1e-9:.3f} s  "
             f"start: {info['starting_time']['nanoseconds_since_epoch'] * 1e-9:.3f} s",
             f"messages: {info['message_count']}"]
    for t in info["topics_with_message_count"]:
        md = t["topic_metadata"]
        lines.append(f"  {md['name']:<44} {md['type']:<46} {t['message_count']}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m smooth_constraint_control.recording.info",
                                     description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p_re = sub.add_parser("reindex", help="regenerate metadata.yaml (and repair a truncated .mcap)")
    p_re.add_argument("bag")
    p_re.add_argument("--no-rewrite", action="store_true",
                      help="only write metadata.yaml, leave the .mcap as it is")
    p_info = sub.add_parser("info", help="print the metadata like `ros2 bag info`")
    p_info.add_argument("bag")
    args = parser.parse_args(argv)
    try:
        if args.command == "reindex":
            r = reindex(args.bag, rewrite=not args.no_rewrite)
            state = "complete" if r.was_complete else f"truncated or damaged ({r.error})"
            print(f"{r.bag}: file was {state}; {r.messages} messages recovered"
                  f"{'; .mcap rewritten' if r.rewritten else ''}; metadata.yaml written")
        else:
            print(summary(args.bag))
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
