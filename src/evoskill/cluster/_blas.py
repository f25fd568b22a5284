"""BLAS threading for the clustering loops."""

from functools import cache

from threadpoolctl import ThreadpoolController


@cache
def _controller():
    return ThreadpoolController()


def single_blas_thread():
    """Context manager running BLAS on one thread, as scikit-learn's KMeans does.

    The loops' matrix products are skinny (samples x a few clusters) and memory-bound: extra
    BLAS threads only add synchronisation, which becomes ruinous (10x slower, measured) when
    the cores are shared with other work such as parallel search workers.
    """
    return _controller().limit(limits=1, user_api="blas")
