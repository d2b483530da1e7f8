"""The scripts that write or check generated parts of docs/, run from a source checkout.

Not part of the installed package: ``python -m doctools.NAME`` from the checkout's root.

- ``claims_doc``: the catalogue and verdicts of docs/claims.md.
- ``docvalues``: the parameter defaults quoted in docs/thesis-reading.md (checked by
  tests/test_docs.py).
- ``docfigures``: the observer figure of docs/parameters.md.
- ``sensitivity``: the margins and the parameter search quoted in docs/parameters.md.
- ``planar_figures``: the planar study's figures and tables of docs/planar.md.
- ``who_leads``: the measurements of docs/who-leads.md (who drives and who brakes the table).
- ``against_fmpy``: our master and fmpy on a folder of FMUs, each against its reference
  result or ours against fmpy (docs/interop.md, "Checking your FMUs against fmpy").
"""
