walls:
  - [[0, 0]]
boxes:
  - {center: [1, 2], size: [0, 1]}
