# ./scripts/tune --controller-class docs/examples/pd_gravity/pd_gravity.py:PdGravity --space THIS_FILE
# PdGravity's keywords, searched log-uniform between the bounds.
omega: [5.0, 60.0]           # rad/s, the PD's bandwidth: kp = omega^2, kd = 2 omega
filter_rad_s: [40.0, 400.0]  # the velocity filter
