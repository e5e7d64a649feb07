# The paper's case mu = 1, L = 3: the plant's mu and every controller's model.
/ampc_controller:
  ros__parameters:
    lam: 3.0
    mu: 1.0
/c_controller:
  ros__parameters:
    lam: 3.0
    mu: 1.0
/dpc_controller:
  ros__parameters:
    lam: 3.0
    mu: 1.0
/fb_controller:
  ros__parameters:
    lam: 3.0
    mu: 1.0
/ff_controller:
  ros__parameters:
    lam: 3.0
    mu: 1.0
/mpc_controller:
  ros__parameters:
    lam: 3.0
    mu: 1.0
/pidoc_controller:
  ros__parameters:
    lam: 3.0
    mu: 1.0
/rl_controller:
  ros__parameters:
    lam: 3.0
    mu: 1.0
/plant:
  ros__parameters:
    mu: 1.0
