# hydra/launcher=ray: each job of a multirun as a Ray task (the hydra-ray-launcher plugin, in the
# [ray] extra: pip install -e '.[ray]'). This file takes the place of the plugin's own option
# with one change: the plugin asks for a 75 MB object store, which Ray 2.x refuses when the
# sweep joins a running cluster, so it asks for none. README, "Running on a cluster".
#   usv-train -m hydra/launcher=ray hydra.launcher.ray.init.address=auto seed=0,1,2,3
_target_: hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher
ray:
  init:  # keyword arguments of ray.init
    address: null  # null: start a Ray of this machine's own; auto or HOST:PORT: join a cluster
    object_store_memory: null
  remote: {}  # keyword arguments of ray.remote for each job, e.g. num_cpus: 1
