#!/usr/bin/env bash
# The CRTBP kind's solver defaults judged on many cases (kinds/crtbp/crtbp.cpp,
# crtbp_default_solver_options): every single-phase transfer of thesis sec. 7.3 up to
# 87.5 days, from its thesis first iterate, variants of them the thesis does not have
# (other phases on the orbits, times of flight and thrusts) and the multi-phase ones, each solved with the 8
# combinations of the trust-region scaling D (eq. 7.7 or the identity), Delta_0 (0.1 or
# 0.01) and model_error_floor (1 or 0.1), with the portfolio off, and last with the
# kind's defaults (its [solver] and built-in portfolio). Prints the final mass of each
# converged solve ("-" when it did not converge) and, per column, how many converged.
#   tools/bench/crtbp_settings.sh [BUILD_DIR=build/release]
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
build=${1:-$here/build/release}
out=$(mktemp -d)
c=$here/configs
# name | base config | overrides (TOML lines separated by ';')
cases=(
  "dro_17.5d|crtbp_dro_dro|"
  "dro_35d|crtbp_dro_dro_35d|"
  "dro_87.5d|crtbp_dro_dro_87p5d|"
  "halo|crtbp_halo_l2_l1|"
  "halo_20000km|crtbp_halo_l2_l1_moon_20000|"
  "halo_25000km|crtbp_halo_l2_l1_moon_25000|"
  "dro_dep+3.35d|crtbp_dro_dro|[departure];phase_days = 3.35"
  "dro_arr-5d|crtbp_dro_dro|[arrival];phase_days = -5.0"
  "dro_0.5N|crtbp_dro_dro|[spacecraft];thrust_n = 0.5"
  "dro_14d|crtbp_dro_dro|[transfer];tof_days = 14.0"
  "halo_11.5d|crtbp_halo_l2_l1|[transfer];tof_days = 11.5"
  "halo_14d|crtbp_halo_l2_l1|[transfer];tof_days = 14.0"
  "halo_1N|crtbp_halo_l2_l1|[spacecraft];thrust_n = 1.0"
  "dro_2phase|crtbp_dro_dro_two_phase|"
  "halo_2phase|crtbp_halo_l2_l1_two_phase|"
  "lyapunov|crtbp_lyapunov_l1_l2|"
)
combos=("7.7 0.1 1.0" "7.7 0.1 0.1" "7.7 0.01 1.0" "7.7 0.01 0.1" "I 0.1 1.0" "I 0.1 0.1" "I 0.01 1.0" "I 0.01 0.1" "defaults")
printf "%-14s" "case"; for k in "${combos[@]}"; do printf " %14s" "$(echo $k | tr ' ' '/')"; done; echo
declare -A ok
for line in "${cases[@]}"; do
  IFS='|' read -r name base over <<< "$line"
  printf "%-14s" "$name"
  for k in "${combos[@]}"; do
    read -r d d0 fl <<< "$k"
    [ "$d" = 7.7 ] && sc="[1.0, 0.3183098861837907, 0.3183098861837907]" || sc="[1.0]"
    f="$out/$name-$(echo $k | tr ' ' '_').toml"
    if [ "$k" = defaults ]; then  # the kind's [solver] and its built-in portfolio
      { echo "extends = \"$c/$base.toml\""; echo "$over" | tr ';' '\n'; } > "$f"
    else
    { echo "extends = \"$c/$base.toml\""; echo "$over" | tr ';' '\n';
      printf '[solver]\ncontrol_scaling = %s\ntrust_region_initial = %s\nmodel_error_floor = %s\n[portfolio]\nenabled = false\n' "$sc" "$d0" "$fl"; } > "$f"
    fi
    if "$build/spiral" solve "$f" -o "${f%.toml}.json" --quiet > "${f%.toml}.log" 2>&1; then
      printf " %14s" "$(grep -o 'final mass [0-9.]*' "${f%.toml}.log" | awk '{print $3}')"
      ok[$k]=$(( ${ok[$k]:-0} + 1 ))
    else
      printf " %14s" "-"
    fi
  done
  echo
done
printf "%-14s" "converged"; for k in "${combos[@]}"; do printf " %14s" "${ok[$k]:-0}/${#cases[@]}"; done; echo
echo "(D / Delta_0 / model_error_floor, portfolio off; defaults = the kind's [solver] and portfolio; configs, solutions and logs in $out)"
