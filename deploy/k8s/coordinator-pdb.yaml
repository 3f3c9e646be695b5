# Keep at least one coordinator up through voluntary disruptions.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: motionsearch-coordinator
  labels:
    app.kubernetes.io/name: motionsearch
    app.kubernetes.io/component: coordinator
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: motionsearch
      app.kubernetes.io/component: coordinator
