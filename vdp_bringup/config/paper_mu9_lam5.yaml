# The paper's case mu = 9, L = 5: the plant's mu and every controller's model.
/ampc_controller:
  ros__parameters:
    lam: 5.0
    mu: 9.0
/c_controller:
  ros__parameters:
    lam: 5.0
    mu: 9.0
/dpc_controller:
  ros__parameters:
    lam: 5.0
    mu: 9.0
/fb_controller:
  ros__parameters:
    lam: 5.0
    mu: 9.0
/ff_controller:
  ros__parameters:
    lam: 5.0
    mu: 9.0
/mpc_controller:
  ros__parameters:
    lam: 5.0
    mu: 9.0
/pidoc_controller:
  ros__parameters:
    lam: 5.0
    mu: 9.0
/rl_controller:
  ros__parameters:
    lam: 5.0
    mu: 9.0
/plant:
  ros__parameters:
    mu: 9.0
