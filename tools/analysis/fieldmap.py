#!/usr/bin/env python3
"""Continuum maps of a run, averaged after the transient on a grid of boxes, with foamreplay
field's definitions (docs/replay.md):

  velocity  each bubble's centroid displacement between consecutive frames per unit pushed
            area, averaged per box (arrows), coloured by the speed over the mean flow 1/width;
  strain    the elastic strain U = (log M - log M0) / 2 of the texture M of the links between
            neighbouring bubbles against the relaxed foam's M0 (colour: its shear part; the
            ellipses draw M);
  t1        T1s per unit foam area per unit pushed area.

    python3 tools/analysis/fieldmap.py run.mcap -q velocity|strain|t1 -o map.png [--nx 25]
                                       [--ny NY] [--transient N] [--csv boxes.csv] [--describe map.json]
"""

import sys

from fieldplot import main

if __name__ == "__main__":
    sys.exit(main(__doc__, ["velocity", "strain", "t1"], "map.png"))
