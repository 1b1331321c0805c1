"""Rebuild the built-in SUMO networks from their plain XML sources with the pip netconvert.

    python sumo_nets/build.py [highway] [ring] [interchange]    (default: all)

Each network folder holds its sources, the built .net.xml and a README quoting the command
printed here. The ring's sources are themselves generated (coopest.sim.nets.write_ring_sources)
for the committed 3 km circumference; `scenario.ring_length_m` builds other sizes at run time.
"""

import sys
from pathlib import Path

from coopest.sim import nets

HERE = Path(__file__).resolve().parent


def main(names: list[str]) -> None:
    for name in names or list(nets.RECIPES):
        folder = HERE / name
        if name == "ring":
            nets.write_ring_sources(folder, nets.RING_DEFAULT_LENGTH_M)
        recipe = nets.RECIPES[name]
        print(f"[{name}] (cd sumo_nets/{name} && {' '.join(recipe.command())})")
        print(f"  -> {recipe.build(folder)}")


if __name__ == "__main__":
    main(sys.argv[1:])
