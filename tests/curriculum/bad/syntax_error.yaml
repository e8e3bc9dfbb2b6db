name: t
task: push
stages:
  - name: a
    delta: [0.9
