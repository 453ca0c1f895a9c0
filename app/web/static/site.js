// Small progressive enhancements; every page works without them.
(function () {
  "use strict";
  var choice = document.querySelector("form.normal-choice select");
  if (choice) { choice.addEventListener("change", function () { choice.form.submit(); }); }
})();
