#!/usr/bin/env bash
# A SLURM batch job: the Monte Carlo tune spread over MPI ranks (docs/mpi.md).
#   sbatch scripts/cluster/tune-monte-carlo.sbatch              (from the repository root, after scripts/bootstrap)
# Every node needs the same build (the same deltatune binary, Open MPI) and the repository on a shared file system:
# the ranks read the same problem and config, and only rank 0 writes the result.
#SBATCH --job-name=deltatune-tune
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=8        # one rank per core; --threads 1 below
#SBATCH --time=01:00:00
#SBATCH --signal=TERM@120          # SIGTERM 2 minutes before the time limit: the search stops and writes its best
#SBATCH --output=deltatune-tune-%j.log
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"
# srun starts the ranks through SLURM's PMI (PMIX_RANK set); `mpirun -np "$SLURM_NTASKS"` works as well.
srun build/deltatune tune problems/paper-case1-monte-carlo.yaml --config configs/tune-monte-carlo.yaml \
  --budget 4000 --seed 1 --threads 1 --out "out/tuned-mc-$SLURM_JOB_ID.yaml" --history "out/tuned-mc-$SLURM_JOB_ID.csv"
