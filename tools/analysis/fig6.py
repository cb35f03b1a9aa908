#!/usr/bin/env python3
"""The paper's figure 6: the bubble pressure field around the obstacle, averaged after the
transient on a grid of boxes. Each frame's bubbles (films as their sampled arcs, obstacle
contacts along the outline, periodic images included) are spread over the boxes by the exact
area they cover, and a box's value is the area- and time-weighted mean of p - <p>, each frame's
mean pressure subtracted (in gamma/L): foamreplay field --quantity pressure's definition.

    python3 tools/analysis/fig6.py run.mcap -o fig6.png [--nx 80] [--ny NY] [--transient N]
                                   [--csv boxes.csv] [--describe fig6.json]
"""

import sys

from fieldplot import main

if __name__ == "__main__":
    sys.exit(main(__doc__, ["pressure"], "fig6.png"))
