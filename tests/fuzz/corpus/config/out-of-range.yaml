devices:
  camera: {driver: sim, rig: rig.yaml}
  projector: {driver: sim}
  arm: {driver: sim}
api: {port: 99999, max_body_kb: -1}
recovery: {reconnects_per_call: 1e400}
