# CPG output -> hip angle mapping: hip_i = offset_i + scale_i * y_i (the seed's "scaling/H,
# offset/H"), set front and hind. Angles in radians; a positive angle swings the foot forward.
#
# `shared` is the one set used for every gait (and for gait schedules); `gaits` may override it
# per gait, with an optional frequency_hz. The starting values are the Webots GhostDog
# controller's (front 0.5 / +0.1, hind 0.8 / -0.2); scripts/tune_mapping.py rewrites this file
# with tuned values and the figures that justify them.
shared:
  front: {offset_rad: 0.1, scale_rad: 0.5}
  hind: {offset_rad: -0.2, scale_rad: 0.8}
gaits: {}
