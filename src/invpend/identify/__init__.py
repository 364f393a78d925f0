"""A rig from its data: a log's format (:mod:`~invpend.identify.log`), an excitation signal to make one
(:mod:`~invpend.identify.excite`), its conventions read or refused (:mod:`~invpend.identify.conventions`, the
logs made ready in :mod:`~invpend.identify.prepare`), the equation-error first guess
(:mod:`~invpend.identify.regression`), the grey-box fit through the rig's own step (:mod:`~invpend.identify.fit`) and
what it writes (:mod:`~invpend.identify.report`). ``invpend excite`` and ``invpend identify`` are its commands;
``docs/guide/own-rig.md`` the way through."""
