"""
batch
-----

Studio scale: many heads rigged on Dask distributed (``usdautorig batch``), with failure
isolation, retries of heads whose worker died, ``--resume`` and a summary of the whole cast.

    from usd_autorig.batch import rig_many
    result = rig_many(["cast/*.obj", "extras.csv"], "out/cast", jobs=2, shapes="arkit")

Needs the ``batch`` extra (``pip install usd-autorig[batch]``: dask and distributed).
"""

from usd_autorig.batch.inputs import HeadJob, collect
from usd_autorig.batch.run import BatchResult, rig_many
from usd_autorig.batch.worker import HeadResult

__all__ = ["BatchResult", "HeadJob", "HeadResult", "collect", "rig_many"]
