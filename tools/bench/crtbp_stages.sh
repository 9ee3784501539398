#!/usr/bin/env bash
# Cold starts of single-phase CRTBP transfers on fine meshes: the thesis' and DADDy's
# transfers at their own stage counts and at 4x them, and the DRO variants no setting of
# tools/bench/crtbp_settings.sh converged on, each from its config's first iterate with
# the kind's defaults (its [solver] and portfolio), one thread, in two columns of
# [transfer] settings. Prints the final mass, iterations and seconds of each; a failed
# solve shows "full" when the thrust ended at its maximum on every stage, else "-".
#   tools/bench/crtbp_stages.sh [BUILD_DIR=build/release] [mesh|control|energy [EPSILONS]]
# mesh (the default): transfer.coarse_mesh_factor 4 (the default) against 1 (off); a
# case the attempts on the full mesh solve is solved the same in both columns.
# control: transfer.control "rsw" (RSW angles about the Moon, eq. 2.10) against
# "synodic" (the angles in the synodic frame, dynamics/crtbp.hpp CrtbpSynodicThrust).
# energy: the config as it is against [continuation] energy_to_fuel = [EPSILONS] (by
# default 1.0, 0.5, 0.0; the energy-to-fuel homotopy, crtbp.hpp ThrottleEnergyTerm).
set -uo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
build=${1:-$here/build/release}
mode=${2:-mesh}
case "$mode" in
  mesh) cols=("coarse_mesh_factor = 4" "coarse_mesh_factor = 1") ;;
  control) cols=('control = "rsw"' 'control = "synodic"') ;;
  energy) cols=("" "[continuation];energy_to_fuel = [${3:-1.0, 0.5, 0.0}]") ;;
  *) echo "crtbp_stages.sh: mode '$mode': expected mesh, control or energy" >&2; exit 2 ;;
esac
out=$(mktemp -d)
c=$here/configs
export OMP_NUM_THREADS=1
# name | base config | overrides (TOML lines separated by ';')
cases=(
  "dro_80|crtbp_dro_dro|"
  "dro_320|crtbp_dro_dro|[transfer];stages = 320"
  "dro_35d_160|crtbp_dro_dro_35d|"
  "dro_35d_640|crtbp_dro_dro_35d|[transfer];stages = 640"
  "halo_120|crtbp_halo_l2_l1|"
  "halo_480|crtbp_halo_l2_l1|[transfer];stages = 480"
  "halo_25000km_480|crtbp_halo_l2_l1_moon_25000|[transfer];stages = 480"
  "dro_dep+3.35d|crtbp_dro_dro|[departure];phase_days = 3.35"
  "dro_arr-5d|crtbp_dro_dro|[arrival];phase_days = -5.0"
  "dro_14d|crtbp_dro_dro|[transfer];tof_days = 14.0"
  "daddy_halo_110|crtbp_daddy_halo|"
  "daddy_halo_440|crtbp_daddy_halo|[transfer];stages = 440"
  "daddy_dro_80|crtbp_daddy_dro|"
  "daddy_dro_320|crtbp_daddy_dro|[transfer];stages = 320"
  "daddy_lyap_150|crtbp_daddy_lyapunov|[transfer];stages = 150"
  "daddy_lyap_600|crtbp_daddy_lyapunov|"
)
printf "%-18s %28s %28s\n" "case" "${cols[0]:-as configured}" "${cols[1]//;/ }"
printf "%-18s %12s %7s %7s %12s %7s %7s\n" "" "m_f (kg)" "iter" "s" "m_f (kg)" "iter" "s"
declare -A ok full
for line in "${cases[@]}"; do
  IFS='|' read -r name base over <<< "$line"
  printf "%-18s" "$name"
  for f in 0 1; do
    col=${cols[$f]}
    t="$out/$name-$f.toml"
    { echo "extends = \"$c/$base.toml\""; echo "$over" | tr ';' '\n'; } > "$t"
    # the column's key goes into [transfer], which the overrides may already have opened;
    # a column that is a table of its own is appended
    if [[ -z "$col" ]]; then :
    elif [[ "$col" == \[* ]]; then echo "$col" | tr ';' '\n' >> "$t"
    elif grep -q '^\[transfer\]' "$t"; then sed -i "/^\[transfer\]/a $col" "$t"
    else printf '[transfer]\n%s\n' "$col" >> "$t"; fi
    s=$(date +%s.%N)
    if "$build/spiral" solve "$t" -o "${t%.toml}.json" --quiet > "${t%.toml}.log" 2>&1; then
      e=$(date +%s.%N)
      it=$(grep -o '[0-9]* iterations, [0-9.]* s ->' "${t%.toml}.log" | awk '{print $1}')
      printf " %12s %7s %7.1f" "$(grep -o 'final mass [0-9.]* kg (propellant' "${t%.toml}.log" | tail -1 | awk '{print $3}')" "$it" "$(echo "$e - $s" | bc)"
      ok[$f]=$(( ${ok[$f]:-0} + 1 ))
    else
      e=$(date +%s.%N)
      # "full": the failed solve ends with the thrust at its maximum on every stage
      # (crtbp_cmd.cpp exit_code), a transfer short of thrust or time rather than a
      # failure to converge
      mark=-; grep -q 'likely needs more thrust' "${t%.toml}.log" && { mark=full; full[$f]=$(( ${full[$f]:-0} + 1 )); }
      printf " %12s %7s %7.1f" "$mark" "" "$(echo "$e - $s" | bc)"
    fi
  done
  echo
done
printf "%-18s %28s %28s\n" "converged" "${ok[0]:-0}/${#cases[@]}" "${ok[1]:-0}/${#cases[@]}"
printf "%-18s %28s %28s\n" "full thrust, failed" "${full[0]:-0}/${#cases[@]}" "${full[1]:-0}/${#cases[@]}"
echo "(configs, logs and solutions in $out)"
