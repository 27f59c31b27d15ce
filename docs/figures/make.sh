#!/usr/bin/env bash
# Reproduce every figure of docs/paper.md: simulate the paper's scenarios and
# the characteristic models with bgc, and render the bond graphs with Graphviz.
#   bash docs/figures/make.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -q
bgc=target/release/bgc
out=docs/figures
data=$(mktemp -d)

# Fig. 8: actuator speed under the oscillating load (scenario H1)
$bgc run models/scenarios/h1.bg -q -o "$data/h1.csv" --plot $out/fig08_h1_speed.png --vars v,pL1,pL2
$bgc run models/scenarios/h1.bg -q -o "$data/h1b.csv" --plot $out/h1_position.png --vars x,xv_T,xv_L

# Figs. 12-16: angle responses and the actuator's pressure difference
for s in p1 p2 p3 p4 p5 s1; do
  $bgc run models/scenarios/$s.bg -q -o "$data/$s.csv" --plot $out/${s}_angle.png --vars phi_ref,phi,dp
done

# The five joints on shared axes (as the paper compares them)
$bgc plot "$data"/p1.csv "$data"/p2.csv "$data"/p3.csv "$data"/p4.csv "$data"/p5.csv \
  --labels "P1 ideal,P2 dead zone,P3 saturation,P4 reduced damping,P5 hard stop" \
  --vars phi,dp --model models/scenarios/p1.bg --title "Pendulum load simulator: 3° step, five joints" \
  -o $out/p_compare.png

# Figs. 2, 12: the joint characteristics; sheet section 1: the valve characteristic
$bgc run models/characteristics/joints.bg -q -o "$data/joints.csv" --plot $out/joint_characteristics.png \
  --x phi --vars tau_ideal,tau_dead_zone,tau_saturation,tau_hard_stop
$bgc run models/characteristics/valve.bg -q -o "$data/valve.csv" --plot $out/valve_characteristic.png \
  --x xv --vars Q_A,Q_B

# The actuator's hydraulic mode (closed ports, no friction)
$bgc run models/characteristics/cylinder_mode.bg -q -o "$data/mode.csv" --plot $out/cylinder_mode.png --vars v,p1

# Bond graphs (Figs. 5, 6, 10) with causal strokes
if command -v dot >/dev/null; then
  $bgc dot models/scenarios/p1.bg | dot -Tsvg > $out/pendulum_load_simulator.svg
  $bgc dot models/characteristics/valve.bg | dot -Tsvg > $out/servo_valve.svg
  $bgc dot models/characteristics/cylinder_mode.bg | dot -Tsvg > $out/cylinder.svg
else
  echo "graphviz (dot) not found: bond-graph drawings skipped" >&2
fi
rm -rf "$data"
echo "figures written to $out"
