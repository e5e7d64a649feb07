# The paper's case mu = 5, L = 5: the plant's mu and every controller's model.
/ampc_controller:
  ros__parameters:
    lam: 5.0
    mu: 5.0
/c_controller:
  ros__parameters:
    lam: 5.0
    mu: 5.0
/dpc_controller:
  ros__parameters:
    lam: 5.0
    mu: 5.0
/fb_controller:
  ros__parameters:
    lam: 5.0
    mu: 5.0
/ff_controller:
  ros__parameters:
    lam: 5.0
    mu: 5.0
/mpc_controller:
  ros__parameters:
    lam: 5.0
    mu: 5.0
/pidoc_controller:
  ros__parameters:
    lam: 5.0
    mu: 5.0
/rl_controller:
  ros__parameters:
    lam: 5.0
    mu: 5.0
/plant:
  ros__parameters:
    mu: 5.0
