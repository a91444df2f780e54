# Quadruped gait phase tables.
#
# Each leg's phase is the fraction of a stride by which it lags the Left Front (LF) leg,
# in [0, 1). Leg codes: LF left front, LH left hind, RH right hind, RF right front.
# The CPG derives its three chain lags (theta12 = LF->LH, theta23 = LH->RH, theta34 = RH->RF)
# from these with the seed's wrap rule (subtract one cycle past 1.0).
#
# Sources
#   seed      - the CPGQuad seed document (phase-difference assemblage; trot and transverse
#               gallop worked examples: theta = 0.5/0.5/0.5 and 0.5/0.1/0.5).
#   golubitsky - M. Golubitsky, I. Stewart, P.-L. Buono, J. J. Collins, "Symmetry in
#               locomotor central pattern generators and animal gaits", Nature 401 (1999)
#               693-695.
#   rotenberg - S. Rotenberg, locomotion lecture notes, gait phase diagrams.
#   owaki     - D. Owaki, T. Kano, K. Nagasawa, A. Tero, A. Ishiguro, "Simple robot suggests
#               physical interlimb communication is essential for quadruped walking",
#               J. R. Soc. Interface 10 (2013) 20120669: footfall order of the walks.
#
# Where sources differ
#   - Walks: a lateral-sequence walk puts each hind footfall just before the fore footfall on the
#     same side (LH, LF, RH, RF at quarter-cycle spacing), i.e. phases after LF of LH 0.75,
#     RH 0.25, RF 0.5; the diagonal-sequence walk mirrors the hind pair (LH 0.25, RH 0.75)
#     (Owaki 2013 for the footfall orders). Texts that quote a single "walk" table differ on
#     which of the two they mean, so both are listed by name.
#   - Transverse gallop: the seed's worked example (0, .5, .6, .1). Published gallop tables differ
#     between animals and authors by about 0.1 cycle in the front-pair and hind-pair offsets.
#   - Rotary gallop and canter are the least standardised; the values below are representative
#     tables in the style of Golubitsky 1999. The seed itself is "unsure about pronk and canter".
#   - Pronk (all legs together) is the limiting gait with every chain lag exactly 0.
#
# min_duty: a walk has no flight phase, so every foot must be down at least half the cycle; the
# tuner holds the walks to it and the benchmark reports it.

gaits:
  walk_lateral:
    phases: {LF: 0.0, LH: 0.75, RH: 0.25, RF: 0.5}
    source: owaki, golubitsky
    speed_class: low
    min_duty: 0.5
  walk_diagonal:
    phases: {LF: 0.0, LH: 0.25, RH: 0.75, RF: 0.5}
    source: owaki, golubitsky
    speed_class: low
    min_duty: 0.5
  trot:
    phases: {LF: 0.0, LH: 0.5, RH: 0.0, RF: 0.5}
    source: seed, golubitsky
    speed_class: middle
  pace:
    phases: {LF: 0.0, LH: 0.0, RH: 0.5, RF: 0.5}
    source: seed, golubitsky
    speed_class: middle
  bound:
    phases: {LF: 0.0, LH: 0.5, RH: 0.5, RF: 0.0}
    source: seed, golubitsky
    speed_class: high
  pronk:
    phases: {LF: 0.0, LH: 0.0, RH: 0.0, RF: 0.0}
    source: seed, golubitsky
    speed_class: unsure
  transverse_gallop:
    phases: {LF: 0.0, LH: 0.5, RH: 0.6, RF: 0.1}
    source: seed
    speed_class: high
  rotary_gallop:
    phases: {LF: 0.0, LH: 0.4, RH: 0.5, RF: 0.9}
    source: golubitsky, rotenberg
    speed_class: high
  canter:
    phases: {LF: 0.0, LH: 0.7, RH: 0.0, RF: 0.3}
    source: golubitsky
    speed_class: unsure
