# RTIBuilder
1
"b.png" 0.0 0.7 0.7
