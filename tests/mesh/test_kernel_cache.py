"""The serial and parallel twins of the mesh passes must not share a numba cache entry:
numba names a cache file by the function's qualified name and keys its entries by
signature and bytecode, not by the `parallel` flag, so two dispatchers of one Python
function would load each other's compiled code (same results, no thread speed-up). Fails if the twins are jitted from the same function again."""
from mesh import kernels as K


def test_serial_and_parallel_passes_have_their_own_cache_files():
    for parallel, serial in ((K.geometry_pass, K.geometry_pass_serial),
                             (K.face_pass, K.face_pass_serial)):
        assert parallel.targetoptions.get("parallel") is True
        assert not serial.targetoptions.get("parallel", False)
        paths = [d._cache._cache_file._index_path for d in (parallel, serial)]
        assert paths[0] != paths[1], paths
