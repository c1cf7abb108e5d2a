"""Constants the tests share."""

#: Standard gravity (m/s^2), the conventional value (3rd CGPM, 1901); the
#: simulated rig's gravity (systems.arm_plant.STANDARD_GRAVITY_M_S2).
G = 9.80665
