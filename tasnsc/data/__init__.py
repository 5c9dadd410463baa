"""Scene data: the common dataset format (:mod:`.scene` types, :mod:`.io`, :mod:`.validation`,
atomic :mod:`.files`), the manoeuvre vocabulary (:mod:`.manoeuvres`), walker kinematics and the
speed thresholds (:mod:`.motion`), corners estimated from tracks (:mod:`.corners`,
:mod:`.walking_lines`), synthetic scenes (:mod:`.synthetic`) and the source adapters
(:mod:`.adapters`: SinD, CSV, lanelet maps).

Imports: :mod:`tasnsc.curbside` (and numpy, pandas, scipy, pyproj, shapely).
"""
