#!/usr/bin/env bash
# Thesis chapter 7, the single-phase CRTBP transfers Spiral reproduces, each beside the
# thesis' value, one solve at a time on one thread (OMP_NUM_THREADS=1):
#   tools/bench/reproduce_ch7.sh [BUILD_DIR] [OUT_DIR]
# 1. DRO to DRO, 17.5 d, 80 stages, 0.25 N, ballistic first iterate (Table 7.1): 1991.54 kg;
#    with t_f and tau free (sec. 7.3.1): 1992.78 kg at 17.6 d, tau -0.45 d, and fixed
#    at those.
# 2. Multi-revolution DROs (Table 7.2): 35 d / 0.15 N 1993.25 kg, 87.5 d / 0.05 N
#    1993.18 kg, 175 d / 0.02 N 1993.04 kg, from 10 % and 50 % transverse throttle.
# 3. Halo L2 to L1, 12.7 d, 120 stages, 1.5 N, ballistic (Table 7.5): 1964.25 kg, closest
#    to the Moon 18,808 km; then r_2,min = 20,000, 25,000, 30,000 (c = 1000) and 35,000 km
#    (c = 100), each from the preceding solution as in the thesis (Table 7.6): 1964.87,
#    1962.31, 1956.59, 1923.28 kg; closest 19,996, 24,985, 29,976, 33,733 km. The
#    four constrained cases are also solved from the ballistic iterate.
# 4. Two phases (sec. 7.3.3, 7.3.6): the DRO in 2 x 40 stages from a first iterate whose
#    second phase starts on the target (1991.54 kg), and the halo in 2 x 120 stages with
#    free durations and tau (1970.62 kg in 27.0 d), also at the thesis' durations, and
#    both with the energy-to-fuel continuation ([continuation] energy_to_fuel = [1, 0]).
# 5. The Lyapunov heteroclinic transfer (sec. 7.3.4), two phases, Cartesian thrust with
#    eps_T 1e-8, 1e-12, 1e-16: 1999.997 kg in 41.5 d; the config frees the second phase's
#    duration (Table 7.4 rounds it), and the table's 18.8 + 22.7 d fixed are solved too.
# 6. DADDy's cases (configs/crtbp_daddy_*.toml: its constants, 1000 kg, 0.5 N, its exhaust
#    velocity: Isp 2000 s at g0 9.81; tools/bench/daddy_crosscheck.py checks its solutions),
#    beside DADDy's final mass as issue 13 quotes it (halo 973.94 kg in 16.6 s, Lyapunov
#    997.49 kg in 111 s) or, for the DRO, as DADDy printed it on this machine (996.3156 kg);
#    the Lyapunov also with transfer.control = "synodic".
# Each solve is followed by spiral verify (adaptive RK8(7) in the CRTBP). Run it on an
# otherwise idle machine: it prints wall times. About three minutes on 2 cores.
set -u
here="$(cd "$(dirname "$0")/../.." && pwd)"
export OMP_NUM_THREADS=1
source "$here/tools/bench/_reproduce.sh"
reproduce_dirs /tmp/spiral-ch7 "$@"
c="$here/configs"
run dro "$c/crtbp_dro_dro.toml"
run dro_free "$c/crtbp_dro_dro_free_time.toml"
printf 'extends = "%s/crtbp_dro_dro.toml"\n[transfer]\ntof_days = 17.6\n[arrival]\nphase_days = -0.45\n' "$c" > "$out/dro_thesis_tf_tau.toml"
run dro_thesis_tf_tau "$out/dro_thesis_tf_tau.toml"
run daddy_halo "$c/crtbp_daddy_halo.toml"
run daddy_dro "$c/crtbp_daddy_dro.toml"
run daddy_lyapunov "$c/crtbp_daddy_lyapunov.toml"
# The same with the angles in the synodic frame (transfer.control = "synodic"): the
# transfer's angular momentum about the Moon reverses, where the RSW frame flips.
printf 'extends = "%s/crtbp_daddy_lyapunov.toml"\n[transfer]\ncontrol = "synodic"\n' "$c" > "$out/daddy_lyapunov_synodic.toml"
run daddy_lyapunov_synodic "$out/daddy_lyapunov_synodic.toml"
run lyapunov "$c/crtbp_lyapunov_l1_l2.toml"
sed -e 's/^free_tof = true$/free_tof = false/' "$c/crtbp_lyapunov_l1_l2.toml" > "$out/lyapunov_table_times.toml"
run lyapunov_table_times "$out/lyapunov_table_times.toml"
run dro_two_phase "$c/crtbp_dro_dro_two_phase.toml"
run halo_two_phase "$c/crtbp_halo_l2_l1_two_phase.toml"
# The two-phase halo at the thesis' durations and phase (12.7 + 1.7, 12.7 - 0.1, tau 0.8), fixed.
sed -e 's/^free_tof = true$/free_tof = false/' -e 's/^free_phase = true$/phase_days = 0.8/' \
    -e '0,/^tof_days = 12.7$/s//tof_days = 14.4/' -e '0,/^tof_days = 12.7$/s//tof_days = 12.6/' \
    "$c/crtbp_halo_l2_l1_two_phase.toml" > "$out/halo_two_phase_thesis_times.toml"
run halo_two_phase_thesis_times "$out/halo_two_phase_thesis_times.toml"
# Both again with the energy-to-fuel continuation ([continuation] energy_to_fuel).
for n in halo_two_phase halo_two_phase_thesis_times; do
  base="$out/$n.toml"; [ $n = halo_two_phase ] && base="$c/crtbp_halo_l2_l1_two_phase.toml"
  printf 'extends = "%s"\n[continuation]\nenergy_to_fuel = [1.0, 0.0]\n' "$base" > "$out/${n}_energy.toml"
  run "${n}_energy" "$out/${n}_energy.toml"
done
run dro_35d "$c/crtbp_dro_dro_35d.toml"
run dro_87p5d "$c/crtbp_dro_dro_87p5d.toml"
run dro_175d "$c/crtbp_dro_dro_175d.toml"
run halo "$c/crtbp_halo_l2_l1.toml"
run halo_20000_cold "$c/crtbp_halo_l2_l1_moon_20000.toml"
run halo_25000_cold "$c/crtbp_halo_l2_l1_moon_25000.toml"
run halo_20000 "$c/crtbp_halo_l2_l1_moon_20000.toml" "$out/halo.json"
run halo_25000 "$c/crtbp_halo_l2_l1_moon_25000.toml" "$out/halo_20000.json"
for r in 30000 35000; do
  w=1000.0; [ $r = 35000 ] && w=100.0
  printf 'extends = "%s/crtbp_halo_l2_l1.toml"\n[problem]\nname = "Halo L2 to L1, Moon at %s km or more"\n[path]\nmoon_distance_min_km = %s.0\nweight = %s\n' \
    "$c" $r $r $w > "$out/halo_$r.toml"
done
run halo_30000_cold "$out/halo_30000.toml"
run halo_35000_cold "$out/halo_35000.toml"
run halo_30000 "$out/halo_30000.toml" "$out/halo_25000.json"
run halo_35000 "$out/halo_35000.toml" "$out/halo_30000.json"
python3 - "$out" <<'PY'
import json, re, sys
out = sys.argv[1]
def sol(n): return json.load(open("%s/%s.json" % (out, n)))
def wall(n): return float(open("%s/%s.wall" % (out, n)).read())
def verify(n):
    t = open("%s/%s.verify" % (out, n)).read()
    psi = re.search(r"\|\|psi\|\| ([0-9.e+-]+)", t)
    moon = re.search(r"closest to the Moon ([0-9.]+) km", t)
    return ("FEASIBLE" if "  FEASIBLE" in t else "NOT FEASIBLE"), (psi.group(1) if psi else "?"), (float(moon.group(1)) if moon else float("nan"))
rows = [("dro", "DRO 17.5 d, 0.25 N (Table 7.1)", 1991.54, None),
        ("dro_free", "  free t_f and tau (sec. 7.3.1)", 1992.78, None),
        ("dro_thesis_tf_tau", "  fixed at the thesis' 17.6 d, -0.45 d", 1992.78, None),
        ("dro_35d", "DRO 35 d, 0.15 N (Table 7.2)", 1993.25, None),
        ("dro_87p5d", "DRO 87.5 d, 0.05 N (Table 7.2)", 1993.18, None),
        ("dro_175d", "DRO 175 d, 0.02 N (Table 7.2)", 1993.04, None),
        ("halo", "Halo L2-L1, free (Table 7.5)", 1964.25, 18808),
        ("halo_20000_cold", "  r2 >= 20,000 km, ballistic start", 1964.87, 19996),
        ("halo_25000_cold", "  r2 >= 25,000 km, ballistic start", 1962.31, 24985),
        ("halo_30000_cold", "  r2 >= 30,000 km, ballistic start", 1956.59, 29976),
        ("halo_35000_cold", "  r2 >= 35,000 km (c 100), ballistic", 1923.28, 33733),
        ("halo_20000", "  r2 >= 20,000 km, from free (7.6)", 1964.87, 19996),
        ("halo_25000", "  r2 >= 25,000 km, from 20,000", 1962.31, 24985),
        ("halo_30000", "  r2 >= 30,000 km, from 25,000", 1956.59, 29976),
        ("halo_35000", "  r2 >= 35,000 km (c 100), from 30,000", 1923.28, 33733),
        ("dro_two_phase", "DRO two phases, 2 x 40 stages (sec. 7.3.3)", 1991.54, None),
        ("halo_two_phase", "Halo two phases, 2 x 120, free dt and tau (7.3.6)", 1970.62, None),
        ("halo_two_phase_thesis_times", "  at the thesis' 14.4 + 12.6 d, tau 0.8 d", 1970.62, None),
        ("halo_two_phase_energy", "  free, energy-to-fuel continuation 1, 0", 1970.62, None),
        ("halo_two_phase_thesis_times_energy", "  thesis' times, energy-to-fuel continuation 1, 0", 1970.62, None),
        ("lyapunov", "Lyapunov L1-L2, 2 x 80, Cartesian, eps_T to 1e-16, free dt_1 (7.3.4)", 1999.997, None),
        ("lyapunov_table_times", "  fixed at Table 7.4's 18.8 + 22.7 d", 1999.997, None),
        ("daddy_halo", "DADDy's halo, 110 segments, 20 d (DADDy)", 973.94, None),
        ("daddy_dro", "DADDy's DRO, 80 segments, 17.5 d (DADDy)", 996.3156, None),
        ("daddy_lyapunov", "DADDy's Lyapunov, 600 segments, 12 d (DADDy)", 997.49, None),
        ("daddy_lyapunov_synodic", "  the same, angles in the synodic frame", 997.49, None)]
print("%-72s %11s %9s %7s %8s %10s %10s  %s" % ("case", "m_f (kg)", "thesis", "iter", "wall s", "min r2 km", "thesis", "spiral verify (||psi||)"))
for n, label, tm, tr in rows:
    try:
        j = sol(n)
    except Exception as e:
        print("%-72s %s" % (label, "no solution (%s)" % e)); continue
    ok, psi, moon = verify(n)
    conv = j["summary"]["termination"]
    tv = j.get("time_variables", {})
    if "phases" in j:
        label += " [%s d, tau %+.2f]" % (" + ".join("%.2f" % p["tof_days"] for p in j["phases"]), j["arrival"]["phase_days"])
    elif tv.get("free_tof") or tv.get("free_phase"):
        label += " [t_f %.3f d, tau %+.3f d]" % (j["tof_days"], j["arrival"]["phase_days"])
    print("%-72s %11.4f %9s %7d %8.2f %10.0f %10s  %s (%s)%s" % (label, j["final_mass_kg"], ("%.3f" if round(tm, 2) != tm else "%.2f") % tm, j["summary"]["iterations"], wall(n),
          moon, "" if tr is None else "{:,}".format(tr), ok, psi, "" if conv == "converged" else "  [" + conv + "]"))
PY
echo "(solutions, logs and verify reports in $out)"
