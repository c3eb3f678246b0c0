# Stability-axis derivatives of the paper's F/A-18-like model (angles rad, rates rad/s).
# Every number carries its source tag, as in shared/aircraft/README.md:
#   [V] verbatim from the named source, [D] derived from [V] numbers, [A] an assumption.
A:
  source: >-
    Schy-Hannah / Young-Schy-Johnson roll-coupling airplane (Mehra, Kessel & Carroll ONR CR-215-248;
    Schy & Hannah, J. Aircraft 14(4) 1977; Young, Schy & Johnson, JGC 1(1) 1978), as in Burkardt's
    test_con p06 / pitcon7. Whether the paper used this airplane is not known.
  derivatives:
    lb:  [-9.99, V]
    lq:  [0.107, V]
    lr:  [0.126, V]
    lba: [-684.4, V]
    lra: [8.39, V]
    lp:  [-3.933, V]
    i1:  [0.727, V]
    lda: [-45.83, V]
    ldr: [-7.64, V]
    mba: [-22.95, V]
    mbq: [-0.987, V]
    mad: [-0.173, V]
    i2:  [0.949, V]
    mde: [-28.37, V]
    za:  [-1.0, V]
    yb:  [-0.196, V]
    nb:  [5.67, V]
    nr:  [-0.235, V]
    np:  [0.002, V]
    npa: [-1.578, V]
    i3:  [0.716, V]
    nq:  [0.0, A]
    nda: [-0.921, V]
    ndr: [-6.51, V]
  flight_condition:
    airspeed_fps: [900.0, A]
    g0_fps2: [32.174, V]
    alpha0_deg: [0.0, A]
    theta0_deg: [0.0, A]
  # aileron, rudder, elevator [deg]; the source gives no rate limits (.inf = none; the 9-g
  # reference needs about 56 deg/s of elevator in the roll-out, above TM-107601's 40 deg/s)
  surface_min_deg: [[-25.0, -30.0, -24.0], A]
  surface_max_deg: [[25.0, 30.0, 24.0], A]
  surface_rate_dps: [[.inf, .inf, .inf], A]
B:
  source: >-
    Geometry and inertia of NASA TM-107601 (Buttrill, Arbuckle & Hoffler 1992) with the UMN nlanal
    F/A-18 alpha-polynomial aerodynamics (Chakraborty, Seiler & Balas) at 10,000 ft, V = 900 ft/s;
    Cm_alpha = -0.30/rad and Cm_alphadot = -1.0/rad assumed.
  derivatives:
    lb:  [-31.3645, D]
    lq:  [0.0, A]
    lr:  [2.1650, D]
    lba: [-199.0117, D]
    lra: [7.0250, D]
    lp:  [-3.3685, D]
    i1:  [0.8110, D]
    lda: [65.2668, D]
    ldr: [6.6329, D]
    mba: [-6.2666, D]
    mbq: [-0.6772, D]
    mad: [-0.1386, D]
    i2:  [0.9713, D]
    mde: [-19.7590, D]
    za:  [-1.6523, D]
    yb:  [-0.2223, D]
    nb:  [6.1259, D]
    nr:  [-0.6052, D]
    np:  [0.1591, D]
    npa: [-0.1550, D]
    i3:  [0.7549, D]
    nq:  [0.0, A]
    nda: [-0.4120, D]
    ndr: [-5.0065, D]
  flight_condition:
    airspeed_fps: [900.0, D]
    g0_fps2: [32.174, V]
    alpha0_deg: [1.421, D]
    theta0_deg: [1.421, D]
  surface_min_deg: [[-25.0, -30.0, -24.0], V]
  surface_max_deg: [[45.0, 30.0, 10.5], V]
  surface_rate_dps: [[100.0, 61.0, 40.0], V]
