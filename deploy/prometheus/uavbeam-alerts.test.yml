# Unit tests of uavbeam-alerts.yml: `promtool test rules uavbeam-alerts.test.yml`
# (tests/gs_metrics.rs runs it where promtool is installed, and checks that
# every series named here is one the GS exports).
rule_files:
  - uavbeam-alerts.yml
evaluation_interval: 5s
tests:
  - interval: 5s
    input_series:
      # Vehicle 1/1: every block measured; from 2 min on, as many fit-failed.
      - series: 'uavbeam_vehicle_blocks_total{instance="gs:9184", job="uavbeam", vehicle="1/1", estimate="measured"}'
        values: '0+100x60'
      - series: 'uavbeam_vehicle_blocks_total{instance="gs:9184", job="uavbeam", vehicle="1/1", estimate="fit-failed"}'
        values: '0x24 0+100x36'
      # The vehicles leave at 105 s.
      - series: 'uavbeam_vehicles{instance="gs:9184", job="uavbeam"}'
        values: '2x20 0x40'
      - series: 'uavbeam_last_heard_seconds{instance="gs:9184", job="uavbeam"}'
        values: '0x20 5+5x40'
      # 2 % of the blocks miss their deadline.
      - series: 'uavbeam_deadline_misses_total{instance="gs:9184", job="uavbeam"}'
        values: '0+2x60'
      - series: 'uavbeam_blocks_total{instance="gs:9184", job="uavbeam"}'
        values: '0+100x60'
      # The front end fails from 50 s on; /healthz with it.
      - series: 'uavbeam_frontend_state{instance="gs:9184", job="uavbeam", state="failing"}'
        values: '0x10 1x50'
      - series: 'uavbeam_healthy{instance="gs:9184", job="uavbeam"}'
        values: '1x10 0x50'
    alert_rule_test:
      - eval_time: 1m
        alertname: UavbeamBeamLost
        exp_alerts: []
      - eval_time: 4m
        alertname: UavbeamBeamLost
        exp_alerts:
          - exp_labels: {severity: critical, instance: "gs:9184", vehicle: "1/1"}
            exp_annotations: {summary: "vehicle 1/1: beam lost on 50% of blocks"}
      - eval_time: 1m
        alertname: UavbeamNoVehicle
        exp_alerts: []
      - eval_time: 4m
        alertname: UavbeamNoVehicle
        exp_alerts:
          - exp_labels: {severity: warning, instance: "gs:9184", job: "uavbeam"}
            exp_annotations: {summary: "uavbeam GS gs:9184: no vehicle heard"}
      - eval_time: 4m
        alertname: UavbeamDeadlineMisses
        exp_alerts:
          - exp_labels: {severity: warning, instance: "gs:9184", job: "uavbeam"}
            exp_annotations: {summary: "uavbeam GS gs:9184: 2% of pilot blocks miss their deadline"}
      - eval_time: 40s
        alertname: UavbeamFrontEndFailing
        exp_alerts: []
      - eval_time: 2m
        alertname: UavbeamFrontEndFailing
        exp_alerts:
          - exp_labels: {severity: critical, instance: "gs:9184", job: "uavbeam", state: "failing"}
            exp_annotations: {summary: "uavbeam GS gs:9184: the array front end is failing"}
      - eval_time: 2m
        alertname: UavbeamUnhealthy
        exp_alerts:
          - exp_labels: {severity: critical, instance: "gs:9184", job: "uavbeam"}
            exp_annotations: {summary: "uavbeam GS gs:9184: /healthz answers 503 (see its body for the reason)"}
