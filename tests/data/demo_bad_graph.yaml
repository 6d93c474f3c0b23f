# Talker that makes every 3rd message invalid (alternately NaN and a short force array).
nodes:
  - name: talker
    package: neck_bringup
    executable: demo_talker
    parameters: [demo_bad.yaml]
  - name: listener
    package: neck_bringup
    executable: demo_listener
