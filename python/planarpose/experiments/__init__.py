"""``planarpose reproduce``: the simulation study (section 4) and timing study (section 5.3.1) of
Collins & Bartoli, "Infinitesimal Plane-based Pose Estimation", IJCV 2014.

Modules: experiments (the E1-E29 parameter table and compared methods), simulation (poses,
points, noise, the Mode 1 ambiguity test), metrics, methods (calling planarpose, scoring),
runner (chunks, workers, seeding, caching), timing, claims, report, cli.
"""
