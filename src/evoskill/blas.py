"""One BLAS thread for the clustering and HMM loops (both engines use this one limiter)."""

from functools import cache

from threadpoolctl import ThreadpoolController


@cache
def _controller():
    return ThreadpoolController()


def single_blas_thread():
    """Context manager running BLAS on one thread, as scikit-learn's KMeans does.

    The loops' matrix products are skinny (samples x a few clusters or states) and
    memory-bound: extra BLAS threads only add synchronisation, which becomes ruinous (10x
    slower, measured) when the cores are shared with other work such as parallel search
    workers. The controller is built on first use, once per process: inspecting the loaded
    libraries takes tens of milliseconds.
    """
    return _controller().limit(limits=1, user_api="blas")
