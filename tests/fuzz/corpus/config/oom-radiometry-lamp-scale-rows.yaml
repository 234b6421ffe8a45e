%YAML:1.0
---
format: toile-calibration
format_version: 1
source: simulator truth
camera:
   width: 200
   height: 160
   camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 3400., 0., 9.9500000000000000e+01, 0., 3400.,
          7.9500000000000000e+01, 0., 0., 1. ]
   distortion_coefficients: !!opencv-matrix
      rows: 1
      cols: 5
      dt: d
      data: [ -5.0000000000000003e-02, 2.0000000000000000e-02, 0., 0.,
          0. ]
camera_rms_px: -1.
projector:
   width: 256
   height: 160
   camera_matrix: !!opencv-matrix
      rows: 3
      cols: 3
      dt: d
      data: [ 1000., 0., 1.2750000000000000e+02, 0., 1000.,
          7.9500000000000000e+01, 0., 0., 1. ]
   distortion_coefficients: !!opencv-matrix
      rows: 1
      cols: 5
      dt: d
      data: [ 0., 0., 0., 0., 0. ]
projector_from_camera:
   rotation_vector: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ 0., 3.5621965539615025e-01, 0. ]
   translation_mm: !!opencv-matrix
      rows: 3
      cols: 1
      dt: d
      data: [ -1.6390484465006662e+02, 0., 1.8308519881124539e+01 ]
projector_rms_px: -1.
arm:
   camera_from_arm:
      rotation_vector: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ -3.1415926535897931e+00, 0., 0. ]
      translation_mm: !!opencv-matrix
         rows: 3
         cols: 1
         dt: d
         data: [ 0., 0., 470. ]
   radius_mm: 400.
   lamp_offset_mm: 0.
   azimuth_offset_deg: 0.
   elevation_offset_deg: 0.
   azimuth_scale: 1.
   elevation_scale: 1.
   sphere_radius_mm: 5.
   rms_px: -1.
   lamp_positions: 5
   highlights_rejected: 0
   spheres:
      []
radiometry:
   dark_level_dn: 64.
   full_scale_dn: 4095.
   gamma: 1.
   response_rms_percent: -1.
   lamp_scale: !!opencv-matrix
      rows: r
      cols: 3
      dt: d
      data: [ 1.6123999999999999e-01, 1.6123999999999999e-01,
          1.6123999999999999e-01 ]
   emission_exponent: 0.
   emission_exponent_fitted: 0
   lamp_intensity: 1.
   setting_exponent: 1.
   setting_exponent_fitted: 0
   target_albedo: 9.8999999999999999e-01
   rms_percent: -1.
   samples: 0
