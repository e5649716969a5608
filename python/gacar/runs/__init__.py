"""Saved runs: the run file's bytes (:mod:`.codec`) and what its records hold
(:mod:`.schema`), loading (:mod:`.load`), the run folder (:mod:`.folder`), the JSON form
(:mod:`.json_form`), the format comparison (:mod:`.formats`) and replay (:mod:`.replay`).
"""
