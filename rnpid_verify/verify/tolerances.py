"""Named tolerances of the certificate, each with the reason for its value."""

# A condition is proved only with a margin above this relative floor. q_e is enclosed to a
# radius of about 1e-11 rad and the workspace suprema are evaluated at its rational centre:
# a margin this large cannot be an artefact of that radius.
MARGIN_FLOOR = 1e-9

# Relative accuracy of the margin of (33): its sign alone decides the condition, so its size
# is reported to 1 % rather than to the constants' tolerance.
CONDITION_TOLERANCE = 1e-2
