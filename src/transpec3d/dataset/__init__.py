"""Data-set layout, manifest, split and loader.

``from transpec3d.dataset import StereoDataset`` is the consumer's entry point; it is
imported lazily so that the layout module stays light.
"""

__all__ = ["StereoDataset"]


def __getattr__(name):
    if name == "StereoDataset":
        from transpec3d.dataset.loader import StereoDataset

        return StereoDataset
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
