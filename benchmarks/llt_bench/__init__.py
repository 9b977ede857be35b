"""A public link-lifetime benchmark with exact answers (see README.md in this folder).

* :mod:`llt_bench.exact`: the mpmath reference that certifies every answer;
* :mod:`llt_bench.families`: the hard-case families that draw the cases;
* :mod:`llt_bench.cases`: the case file (``cases.json``);
* :mod:`llt_bench.methods`: adapters of the methods scored;
* ``generate.py`` / ``score.py``: regenerate the cases / score every method.
"""
