name: t
<<: 5
task: push
