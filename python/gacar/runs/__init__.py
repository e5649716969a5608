"""Saved runs: the run file's bytes (:mod:`.codec`: its arrays :mod:`.arrays`, frames
:mod:`.frames` and locked writer :mod:`.writer`) and what its records hold
(:mod:`.schema`), loading (:mod:`.load`), the run file written as a run trains
(:mod:`.recorder`), the run folder (:mod:`.folder`), the JSON form (:mod:`.json_form`),
the format comparison (:mod:`.formats`) and replay (:mod:`.replay`).
"""
