#!/bin/bash
# usage: run.sh NAME [extra oddmem run args]; runs NAME.toml -> NAME.h5, niced, one thread
cd "$(dirname "$0")"
name=$1; shift
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
args="--out $name.h5 --quiet"
[ -f $name.h5 ] && args="$args --resume"
/usr/bin/time -v nice -n 19 python -m oddmem.cli run $name.toml $args "$@" > $name.log 2>&1
echo "rc=$?" >> $name.log
