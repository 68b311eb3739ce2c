#!/bin/sh
# Regenerates this example from nothing but SUMO's own tools (eclipse-sumo 1.28.0 from PyPI).
# Run from this folder: sh generate.sh. See PROVENANCE.md.
set -e
TOOLS="$(python -c 'import sumo; print(sumo.SUMO_HOME)')/tools"
# A 2x2 grid of signalised 4-way junctions, 150 m apart, two lanes per direction, 13.89 m/s,
# with 100 m approach roads on the fringe (where vehicles enter and leave).
netgenerate --grid --grid.number 2 --grid.length 150 --grid.attach-length 100 \
    --default.lanenumber 2 --default.speed 13.89 --tls.guess true --no-turnarounds true \
    --seed 1 -o grid.net.xml
# 100 vehicles over 300 s (one every 3 s) between fringe edges, at least 200 m apart,
# all of the vehicle type in car.vtype.xml, routed once by duarouter (-r).
python "$TOOLS/randomTrips.py" -n grid.net.xml -b 0 -e 300 -p 3 --seed 42 \
    --fringe-factor 1000 --min-distance 200 --trip-attributes 'type="car"' \
    --additional-file car.vtype.xml -o trips.xml -r routes.rou.xml
rm -f trips.xml routes.rou.alt.xml
