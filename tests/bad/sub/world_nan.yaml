walls:
  - [[0, 0], [.inf, 1]]
boxes:
  - {center: [1, .nan], size: [1, 1]}
