#!/bin/bash
# Pictures of a `cluster` run (issue 17 item 5), by hand: column density at 0.5, 1.0, 1.2 and
# 1.4 t_ff (dumps 10, 20, 24, 28 with the scene's dtmax_tff = 0.05) on one view and colour range,
# t = 0 with velocity arrows, the same four frames through Splash (its documented headless recipe,
# ../shared/docs/reading-dumps-with-splash-and-sarracen.md), and a movie of every dump (ffmpeg).
#
#     bash examples/cluster_frames.sh RUN_DIR OUT_PREFIX
#
# e.g. bash examples/cluster_frames.sh examples/output/cluster_baro_ind_N20000 examples/output/cluster_frames/N20000
set -euo pipefail
run=$1; out=$2
sph=${SPH:-target/release/sph}
mkdir -p "$(dirname "$out")"
frames=("$run"/c_00010 "$run"/c_00020 "$run"/c_00024 "$run"/c_00028)
# log10 Sigma from -4.5 to 0.5 g/cm^2 on every frame
$sph plot render "$run"/c_00000 --vectors --vmin -4.5 --vmax 0.5 --out "${out}_t0"
$sph plot render "${frames[@]}" --vmin -4.5 --vmax 0.5 --out "$out"
tmp=$(mktemp -d)
$sph plot render "$run"/c_0???? --vmin -4.5 --vmax 0.5 --movie "${out}.mp4" --out "$tmp/f"
# Splash: the same four dumps, column density in code units (Msun/au^2: 1 = 8.89e6 g/cm^2),
# the same colour range, a fixed view of ±70 000 au
cat > "$tmp/r.defaults" <<'NML'
&dataopts /
&plotopts /
&pageopts
 iadapt=F,
/
&renderopts /
&vectoropts /
&xsecrotopts /
&powerspecopts /
&exactopts /
&exactparams /
&multi
 itrans(6)=1,
/
NML
printf '%s\n' '-70000 70000' '-70000 70000' '-70000 70000' '0 1' '0 1' '3.6e-12 3.6e-7' > "$tmp/r.limits"
timeout 600 splash -f phantom -p "$tmp/r" --codeunits -x 1 -y 2 -r 6 \
    -dev "$(realpath "$(dirname "$out")")/$(basename "$out")_splash.png/png" "${frames[@]}" \
    </dev/null > "$tmp/splash.log" 2>&1
rm -rf "$tmp"
ls "${out}"*
