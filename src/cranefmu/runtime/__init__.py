"""The FMU runtime: everything that runs inside an FMU, and nothing else.

``cranefmu build`` bundles this folder whole into every FMU under a build-specific name
(``cranefmu_<version>_<hash>``), so its modules import each other relatively and import
nothing but the standard library, numpy and pythonfmu (tests/test_package_rules.py).

* models: :mod:`.plant` (with :mod:`.friction`), :mod:`.drive`, :mod:`.trajectory`,
* :mod:`.control`: the controller of the paper's Fig. 2,
* :mod:`.params`, :mod:`.errors`: parameter tables and the errors that name the field,
* :mod:`.fmus`: the thin FMI 2.0 bindings.
"""
