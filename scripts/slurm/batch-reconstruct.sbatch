#!/usr/bin/env bash
# A Slurm job array over a list of sequences, one sequence per array task (docs/batch.md, "Slurm"): task i runs
# scripts/batch-reconstruct-one on the i-th sequence of LIST (blank lines and '#' comments not counted), and a
# dependent job tabulates the batch with scripts/batch-summary. Submit from the checkout's root:
#
#   n=$(grep -cv -e '^[[:space:]]*$' -e '^[[:space:]]*#' seqs.txt)
#   job=$(sbatch --parsable --array=1-"$n"%32 scripts/slurm/batch-reconstruct.sbatch seqs.txt out/)
#   sbatch --dependency=afterany:"$job" --wrap "scripts/batch-summary out/ --sequences seqs.txt"
#
# Arguments: LIST OUTROOT [batch-reconstruct-one options, e.g. --resume] [-- RECONSTRUCT_OPTIONS...].
# Paths in LIST and OUTROOT must be visible from the compute nodes (a shared file system).
#SBATCH --job-name=hdrslam-batch
#SBATCH --cpus-per-task=4
#SBATCH --mem=8G
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

if [ $# -lt 2 ] || [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  echo "usage: sbatch --array=1-N $0 LIST OUTROOT [options] [-- RECONSTRUCT_OPTIONS...]" >&2
  exit 2
fi
list="$1" out_root="$2"
shift 2
# sbatch runs a copy of this file from its spool directory, so the checkout is where the job was submitted
# (or HDRSLAM_ROOT); the tools are its build/tools unless HDRSLAM_TOOLS_DIR says otherwise.
root="${HDRSLAM_ROOT:-$SLURM_SUBMIT_DIR}"
sequence="$(grep -v -e '^[[:space:]]*$' -e '^[[:space:]]*#' "$list" | sed -n "${SLURM_ARRAY_TASK_ID}p")"
if [ -z "$sequence" ]; then
  echo "$list has no sequence number $SLURM_ARRAY_TASK_ID (is --array larger than the list?)" >&2
  exit 2
fi
case "$sequence" in /*) ;; *) sequence="$SLURM_SUBMIT_DIR/$sequence" ;; esac
exec "$root/scripts/batch-reconstruct-one" --threads "${SLURM_CPUS_PER_TASK:-1}" "$sequence" "$out_root" "$@"
