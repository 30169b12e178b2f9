#!/usr/bin/python3
"""torchrun for Debian's torch 1.13 on Python 3.11: the same command line as `torchrun`.

torch 1.13's torchrun parses --redirects/--tee with Std.from_str, which iterates an IntFlag; since
Python 3.11 that iteration skips the zero member Std.NONE, so the default "0" becomes None and
torchrun dies with "'NoneType' object has no attribute 'get'". This wrapper converts the values
with Std(int) instead and runs torch.distributed.run unchanged:

    /usr/bin/python3 tools/torch/torchrun.py --standalone --nproc_per_node=2 \
        tools/torch/r4d_mirror.py train --synthetic 8 --steps 3 --out model.safetensors
"""
import re
import sys

from torch.distributed.elastic.multiprocessing import api
from torch.distributed.run import main


def _from_str(vm):
    if re.fullmatch(r"[0-7]", vm):
        return api.Std(int(vm))
    return {int(i): api.Std(int(v)) for i, v in (p.split(":") for p in vm.split(","))}


api.Std.from_str = staticmethod(_from_str)

if __name__ == "__main__":
    sys.exit(main())
