"""The paper's tables as data; :data:`TABLES` maps a table name to its :class:`TableSpec`."""

from prgflow.experiments.spec import TableSpec
from prgflow.experiments.tables import diff_arch, diff_compression, diff_inputs, diff_loss_func, diff_warping, trad_methods
from prgflow.registry import Registry

TABLES: Registry[TableSpec] = Registry("experiment table")
for _t in (diff_warping.TABLE, diff_arch.LARGE, diff_arch.SMALL, diff_inputs.TABLE, diff_loss_func.TABLE, diff_compression.TABLE, trad_methods.TABLE):
    TABLES.add(_t.name, _t)

FIGURES = ("AccCombined",)
