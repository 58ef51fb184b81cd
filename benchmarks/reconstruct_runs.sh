# Sourced by the benchmark scripts that run rba_reconstruct: `run NAME DATASET PATH [FLAGS...]`
# writes the run's outputs to $work/NAME and its messages to $work/NAME.log, and stops the
# script with the log when the run fails. Needs $work and $bin (the build's tools/).
run() {  # name dataset path [args...]
  local name="$1" type="$2" path="$3"
  shift 3
  "$bin/rba_reconstruct" --dataset="$type" --path="$path" --out="$work/$name" --progress=false \
    "$@" > "$work/$name.log" 2>&1 || { cat "$work/$name.log"; exit 1; }
}
