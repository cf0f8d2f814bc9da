"""The committed result files, the command behind each, and ``prgflow report`` (regenerate, check).

- :mod:`prgflow.results.entry`: what an entry is (outputs, the steps that write them, a quick variant,
  the shipped weights they read, a rough cost) and how its placeholders are filled in;
- :mod:`prgflow.results.registry`: every entry, by name (the catalogue modules register them);
- :mod:`prgflow.results.manifest`: ``docs/results/.report.json``, what each entry was regenerated from,
  and whether it is still current;
- :mod:`prgflow.results.coverage`: which files of ``docs/results`` no entry accounts for;
- :mod:`prgflow.results.runner`: runs the entries' steps, resumably.
"""
