"""The study kinds a scenario's [[sweeps]] tables name, behind one registry.

A kind is a module that defines:

- ``KINDS``: ``{kind: its keys}`` for each kind name it runs (a module may run several);
- ``ON_ACC_DTL``: whether a sweep of the kind calls for the study's ACC-DTL plot (curves.csv,
  acc_dtl.png, which then show every sweep's curves);
- ``parse(ctx, raw, path, name, kind, scope) -> spec``: its table checked (the loader has
  checked the keys; ``scope`` is a ``common.Scope``); the spec has ``name``, ``kind`` and
  ``curve_names`` (the curves a claim can name as sweep.curve; empty: one curve);
- ``run(spec, scenario, executor) -> result``: on the study's executor, so that it is
  stored, resumed and run on Dask like every other; the result has ``spec``;
- ``curves(result) -> {name: frame}``: its usable points (acc, dtl, sws) by curve name;
- ``write(result, folder, metrics) -> [files]`` and ``markdown(result, study) -> [lines]``:
  its files and its section of the study's report.

A new kind is one module and one line in ``registry._MODULES``.
"""
