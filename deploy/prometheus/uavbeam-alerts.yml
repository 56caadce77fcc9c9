# Example Prometheus alerting rules for `uavbeam gs` with `[metrics] listen`
# (docs/metrics.md). Load with `rule_files: [uavbeam-alerts.yml]` and scrape
# the GS as job "uavbeam", e.g.
#   scrape_configs:
#     - job_name: uavbeam
#       scrape_interval: 5s
#       static_configs: [{targets: ["127.0.0.1:9184"]}]
# Every metric named here is one the GS exports (tests/gs_metrics.rs checks).
groups:
  - name: uavbeam
    rules:
      - alert: UavbeamDown
        expr: up{job="uavbeam"} == 0
        for: 30s
        labels:
          severity: critical
        annotations:
          summary: "uavbeam GS {{ $labels.instance }} is not answering scrapes"

      - alert: UavbeamUnhealthy
        expr: uavbeam_healthy == 0
        for: 30s
        labels:
          severity: critical
        annotations:
          summary: "uavbeam GS {{ $labels.instance }}: /healthz answers 503 (see its body for the reason)"

      - alert: UavbeamBeamLost
        # The beam rested on a failed estimate (fit failed, at the edge of
        # the search, inconsistent with the prediction, or too weak to be a
        # detection) on more than a fifth of the vehicle's blocks.
        expr: |
          sum by (instance, vehicle) (rate(uavbeam_vehicle_blocks_total{estimate=~"fit-failed|at-edge|inconsistent|low-snr"}[1m]))
            / sum by (instance, vehicle) (rate(uavbeam_vehicle_blocks_total[1m])) > 0.2
        for: 15s
        labels:
          severity: critical
        annotations:
          summary: "vehicle {{ $labels.vehicle }}: beam lost on {{ $value | humanizePercentage }} of blocks"

      - alert: UavbeamBeamBlocked
        expr: |
          sum by (instance, vehicle) (rate(uavbeam_vehicle_blocks_total{estimate="blockage"}[1m]))
            / sum by (instance, vehicle) (rate(uavbeam_vehicle_blocks_total[1m])) > 0.2
        for: 15s
        labels:
          severity: critical
        annotations:
          summary: "vehicle {{ $labels.vehicle }}: path blocked on {{ $value | humanizePercentage }} of blocks"

      - alert: UavbeamLowGain
        expr: uavbeam_vehicle_gain{kind="achieved"} < 0.8
        for: 30s
        labels:
          severity: warning
        annotations:
          summary: "vehicle {{ $labels.vehicle }}: mean beam gain {{ $value }}"

      - alert: UavbeamNoVehicle
        expr: uavbeam_vehicles == 0 or uavbeam_last_heard_seconds > 10
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "uavbeam GS {{ $labels.instance }}: no vehicle heard"

      - alert: UavbeamVehicleLinkLost
        expr: uavbeam_vehicle_link_up == 0
        for: 10s
        labels:
          severity: critical
        annotations:
          summary: "vehicle {{ $labels.vehicle }}: telemetry link lost ({{ $value }})"

      - alert: UavbeamGpsStale
        expr: uavbeam_vehicle_gps_age_seconds > 1
        for: 10s
        labels:
          severity: warning
        annotations:
          summary: "vehicle {{ $labels.vehicle }}: newest GPS fix {{ $value }} s old"

      - alert: UavbeamDeadlineMisses
        expr: rate(uavbeam_deadline_misses_total[5m]) / clamp_min(rate(uavbeam_blocks_total[5m]), 1e-9) > 0.01
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "uavbeam GS {{ $labels.instance }}: {{ $value | humanizePercentage }} of pilot blocks miss their deadline"

      - alert: UavbeamFrontEndErrors
        expr: |
          sum by (instance) (rate(uavbeam_frontend_requests_total{outcome=~"timeout|malformed|refused|io"}[1m]))
            / clamp_min(sum by (instance) (rate(uavbeam_frontend_requests_total{outcome!="out_of_time"}[1m])), 1e-9) > 0.05
        for: 30s
        labels:
          severity: warning
        annotations:
          summary: "uavbeam GS {{ $labels.instance }}: {{ $value | humanizePercentage }} of front-end requests fail"

      - alert: UavbeamFrontEndFailing
        expr: uavbeam_frontend_state{state="failing"} == 1
        for: 10s
        labels:
          severity: critical
        annotations:
          summary: "uavbeam GS {{ $labels.instance }}: the array front end is failing"

      - alert: UavbeamAdmissionRefusals
        expr: uavbeam_vehicles_waiting > 0
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "uavbeam GS {{ $labels.instance }}: {{ $value }} vehicles refused by admission control"

      - alert: UavbeamBusLost
        expr: uavbeam_bus_connected == 0
        for: 5s
        labels:
          severity: critical
        annotations:
          summary: "site {{ $labels.site }}: track bucket lost, leases not renewed"
