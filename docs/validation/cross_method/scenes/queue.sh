#!/bin/bash
# runs the named scenes one after another (run.sh each)
cd "$(dirname "$0")"
for n in "$@"; do ./run.sh $n; done
