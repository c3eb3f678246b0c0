"""``identify``: the F-16's structured-model derivatives from JSBSim at a flight condition.

    identify [--altitude-ft 5000] [--airspeed-fps 900] [--pitch-hinges-deg A ...] [--output FILE]

Trims the F-16 level at the condition and identifies every derivative the 8-state model, the
reference and the controller need (``smrac_ros.aircraft.identify``), each tagged with how it
was obtained; with ``--pitch-hinges-deg``, also the hinge slopes of ``controller.pitch_terms``
(``hinge_slopes``). Prints the YAML, or writes it to FILE. Exit 2 for a condition that cannot be trimmed, 1 when JSBSim or its cache cannot be used.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Optional

from smrac_ros.aircraft.identify import TrimError, hinge_slopes, identify, to_yaml
from smrac_ros.errors import exits_on_setup_error


@exits_on_setup_error("identify")
def main(argv: Optional[list] = None) -> int:
    ap = argparse.ArgumentParser(prog="identify", description="The F-16's structured-model derivatives from JSBSim")
    ap.add_argument("--altitude-ft", type=float, default=5000.0)
    ap.add_argument("--airspeed-fps", type=float, default=900.0)
    ap.add_argument("--pitch-hinges-deg", type=float, nargs="+", metavar="ALPHA",
                    help="also the slopes of the hinge terms max(0, alpha - ALPHA) (controller.pitch_hinges_deg)")
    ap.add_argument("--output", help="write the YAML here (default: print it)")
    args = ap.parse_args(argv)
    try:
        text = to_yaml(identify(args.altitude_ft, args.airspeed_fps))
        if args.pitch_hinges_deg:
            import yaml
            values, tags = hinge_slopes(args.altitude_ft, args.airspeed_fps,
                                        tuple(math.radians(a) for a in sorted(set(args.pitch_hinges_deg))))
            text += yaml.safe_dump({"pitch_terms": {k: [v, tags[k]] for k, v in values.items()}}, sort_keys=False)
    except TrimError as exc:
        print(f"identify: {exc}", file=sys.stderr)
        return 2
    if args.output:
        with open(args.output, "w") as fh:
            fh.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
