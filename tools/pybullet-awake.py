"""Runs the PyBullet peer (../shared/peers/pybullet_scene.py, or the script given first) with
sleeping off: every body it loads gets ACTIVATION_STATE_DISABLE_SLEEPING, so objects at rest
stay awake and their contacts are solved every step, as MuJoCo (which never sleeps) and handme's
`physics_awake_steps_per_s` solve them. The peer itself is unchanged.
Usage: python tools/pybullet-awake.py [PEER_SCRIPT] [PEER ARGS...]"""
import os
import runpy
import sys

import pybullet as p

here = os.path.dirname(os.path.abspath(__file__))
default_peer = os.path.join(here, "..", "..", "shared", "peers", "pybullet_scene.py")
args = sys.argv[1:]
peer = args.pop(0) if args and args[0].endswith(".py") else default_peer


def awake(body):
    for link in range(-1, p.getNumJoints(body)):
        p.changeDynamics(body, link, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING)
    return body


load_urdf, load_sdf = p.loadURDF, p.loadSDF
p.loadURDF = lambda *a, **k: awake(load_urdf(*a, **k))
p.loadSDF = lambda *a, **k: tuple(awake(b) for b in load_sdf(*a, **k))
sys.argv = [peer] + args
runpy.run_path(peer, run_name="__main__")
