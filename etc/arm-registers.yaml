# The light arm's Modbus register map (docs/register-map.md). These are the driver's defaults;
# change the addresses, scales, bits and command codes to match the arm's controller.
# Read by the modbus-tcp / modbus-rtu drivers (`register_map:` in the arm's section) and by
# toile-sim-arm --register-map.
unit_id: 1
angle_deg_per_count: 0.01      # signed 16-bit counts: +-327.67 degrees
intensity_per_count: 0.001     # lamp intensity 0..1 as 0..1000

holding:                       # function codes 3 (read), 6 and 16 (write)
  target_azimuth: 0
  target_elevation: 1
  command_sequence: 2          # the arm acts on a command only when this differs from the last it took
  command: 3                   # writing it issues the command (the driver writes it last)
  lamp_on: 4                   # 0 off, 1 on
  lamp_intensity: 5

input:                         # function code 4
  status: 0                    # bits below
  azimuth: 1                   # position readback
  elevation: 2
  accepted_sequence: 3         # the command_sequence of the last command taken
  fault_code: 4                # 0 none, 1 target outside limits, 2 not homed, 3 e-stopped, 4 unknown command

status_bits:
  busy: 0                      # moving, or settling
  homed: 1
  fault: 2                     # fault_code != 0; cleared by clear_fault
  emergency_stop: 3
  lamp: 4

commands:
  move: 1
  stop: 2
  home: 3
  emergency_stop: 4
  clear_emergency_stop: 5
  clear_fault: 6
