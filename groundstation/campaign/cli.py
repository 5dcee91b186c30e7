"""``python -m groundstation campaign <file>``: run a campaign file, resumably, in parallel.

Exit status 0 when every trial is ok, 1 when some failed (they are listed, and in the
summary), 2 for a bad campaign file (groundstation.cli lists the command).
"""

from __future__ import annotations

import argparse
import signal
import sys
from dataclasses import replace
from pathlib import Path


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError("must be at least 1")
    return value


def arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("campaign", type=Path, help="campaign file (config/campaigns/*.toml)")
    p.add_argument("--workers", type=_positive, default=None, help="processes (default: cores)")
    p.add_argument(
        "--out", type=Path, default=None, help="output directory (default: runs/campaigns/<name>)"
    )
    p.add_argument(
        "--trials",
        type=_positive,
        default=None,
        help="trials per case instead of the file's (seeds first_seed...): a quick look; "
        "the records count towards the full campaign in the same --out",
    )
    p.add_argument("--fresh", action="store_true", help="rerun trials that already have records")
    p.add_argument(
        "--report",
        type=Path,
        default=None,
        help="also write the results report here (e.g. docs/results.md; its figures go to "
        "the figures/ folder beside it)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    from groundstation.campaign import load_campaign, run_campaign
    from groundstation.campaign.report import (
        summary,
        this_run_line,
        throughput_line,
    )
    from groundstation.campaign.results_text import write_results

    campaign = load_campaign(args.campaign)
    if args.trials is not None:
        campaign = replace(campaign, trials=args.trials)
    out = args.out or Path("runs") / "campaigns" / campaign.name
    _say(f"campaign {campaign.name}: {args.campaign} -> {out}")
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a SIGTERM ends the workers too
    try:
        result = run_campaign(
            campaign, out, workers=args.workers, progress=not args.no_progress, fresh=args.fresh
        )
    finally:
        signal.signal(signal.SIGTERM, previous)
    data = summary(result)
    _say(
        f"{result.flown} trials flown, {result.skipped} already recorded; "
        f"{data['ok']} of {data['trials']} ok"
    )
    _say(this_run_line(data["throughput"]))
    _say(throughput_line(data["throughput"]))
    for e in data["errors"]:
        _say(f"  error: {e['trial_id']}: {e['error']}")
    _say(f"summary: {out / 'summary.md'}; trials: {out / 'trials.csv'}")
    if args.report is not None:
        _say(f"report: {write_results(result, args.report)}")
    return 0 if not data["errors"] else 1


def _say(line: str) -> None:
    sys.stdout.write(line + "\n")
    sys.stdout.flush()
