# A real rig's configuration for toiled: copy it, set your devices, and check it with
#   toiled --config rig.yaml --check-config
# which reads and validates every section (each device's by its driver) and opens nothing.
# docs/devices.md describes each driver, docs/daemon.md the other sections; unknown keys are
# errors that name the line. Each device has one active section; the lines starting "# camera:",
# "# projector:" and "# arm:" are the other drivers, whole, ready to replace it.

devices:
  # A GigE Vision or USB3 Vision camera through Aravis (arv-tool-0.8 lists the ids).
  camera:
    driver: aravis
    serial: "21874512"             # or id: "Basler-21874512"; neither: the only camera
    region: [0, 0, 2448, 2048]     # x, y, width, height on the sensor
    buffers: 8
    packet_size: 0                 # GigE: 0 negotiates
    hardware_trigger_line: Line1   # wired to the projector's TRIG_OUT1
    late_frame_ms: 500
  # camera: {driver: v4l2, device: /dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920-video-index0, width: 1920, height: 1080, buffers: 4, settle_frames: 2}

  # A TI DLP LightCrafter 4500: USB HID control (etc/udev/70-toile.rules), patterns over HDMI.
  projector:
    driver: lightcrafter
    display: {monitor: HDMI-2, width: 912, height: 1140}
    frame_period_us: 16667         # 60 Hz video
    exposure_us: 16667             # the period, or at least 230 us shorter
    trigger_invert: false
  # projector: {driver: display, monitor: HDMI-1, width: 1920, height: 1080, settle_frames: 1}

  # The Modbus light arm (docs/register-map.md); toile-sim-arm simulates its controller.
  arm:
    driver: modbus-tcp
    host: 192.168.10.20
    port: 502
    limits: {azimuth_min_deg: -180, azimuth_max_deg: 180, elevation_min_deg: 5, elevation_max_deg: 85}
    response_timeout_ms: 200
  # arm: {driver: modbus-rtu, device: /dev/ttyUSB0, baud: 19200, parity: N, data_bits: 8, stop_bits: 1, register_map: arm-registers.yaml}

# calibration: rig-calibration.yaml   # toile calibrate writes it; relative to this file

scan:                         # the standard plan: structured light at each exposure, then the lamps
  geometry_exposures_us: [6000, 36000]
  reflectance_exposures_us: [3000, 20000]
  pixel_format: BayerRG12
  phase_steps: 8
  phase_period_px: 8
  rings:
    - {elevation_deg: 15, count: 12}
    - {elevation_deg: 35, count: 12, azimuth_offset_deg: 15}
    - {elevation_deg: 55, count: 8}
    - {elevation_deg: 75, count: 4, azimuth_offset_deg: 45}

plans:                        # toiled --plan calibration|arm|radiometry: the operator places each target
  calibration: {poses: 12, exposures_us: [20000]}
  arm: {sphere_positions: 3, sphere_radius_mm: 12.5}
  radiometry: {white_target_albedo: 0.99}

storage:
  margin_mb: 256              # free space kept beyond the scan's estimate

recovery:
  reconnect_timeout_ms: 10000 # a device that went away is waited for this long
  reconnects_per_call: 3

processing:
  after_scan: true
  figures: false
  heightfield:
    canvas: {expected_size_mm: [400, 300]}   # the canvas inside its frame: a mismatch is reported
  jobs: {workers: 1, max_pending: 16}

api:                          # toiled --storage: the control API (docs/api.md)
  port: 8750
  allowed_hosts: [localhost, 127.0.0.1]
