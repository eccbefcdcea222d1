"""The inline CSS and JavaScript of the HTML report (:mod:`experiments.report`).

``JS`` makes the leaderboard table sortable (click a header; again to reverse; empty cells
last) and filterable (a text box: every word must occur in the line; a select per map,
method and executor), and draws the trajectory viewer on its ``<canvas>`` from the JSON in
``<script id="viewer-data">``: the map's blocked cells, its disinfection targets coloured by
the run's dose, the planned waypoints dashed and the trajectory coloured by speed. It sets
``data-run`` and ``data-segments`` on the canvas and ``window.reportViewer`` (``draw``,
``data``) for tests. Plain ES5, no library, no network.
"""

from __future__ import annotations

__all__ = ["CSS", "JS"]

CSS = """
body{font:14px/1.4 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:1.2em 2em;
color:#222;background:#fff}
h1{font-size:1.6em;margin:.2em 0}h2{margin-top:1.6em;border-bottom:1px solid #ddd}
code{background:#f4f4f4;padding:0 .2em}.hint,.desc{color:#555}
.summary li{margin:.1em 0}
.filters{display:flex;flex-wrap:wrap;gap:1em;align-items:center;margin:.5em 0}
.filters input{width:18em}#lb-count{color:#666}
.scroll{overflow-x:auto;max-height:75vh;overflow-y:auto;border:1px solid #ddd}
table#leaderboard{border-collapse:collapse;font-size:12.5px;white-space:nowrap}
#leaderboard th{position:sticky;top:0;background:#f0f0f0;cursor:pointer;user-select:none;
padding:.35em .6em;border-bottom:2px solid #bbb;text-align:right}
#leaderboard th[data-type=text]{text-align:left}
#leaderboard th.asc::after{content:" \\25B2";font-size:.8em}
#leaderboard th.desc::after{content:" \\25BC";font-size:.8em}
#leaderboard td{padding:.25em .6em;border-bottom:1px solid #eee;text-align:right}
#leaderboard tbody tr:hover{background:#fff7d6;cursor:pointer}
#leaderboard td:nth-child(-n+4){text-align:left}
.sd{color:#888;font-size:.9em}
.sw{display:inline-block;width:.85em;height:.85em;border-radius:2px;margin-right:.35em;
vertical-align:-.1em;border:1px solid rgba(0,0,0,.25)}
.figs{display:flex;flex-wrap:wrap;gap:1em}
figure{margin:0;max-width:100%}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{color:#555;font-size:.9em}
.viewer{display:flex;flex-wrap:wrap;gap:1.5em;align-items:flex-start}
#traj-canvas{border:1px solid #ccc;max-width:100%}
.side{min-width:16em}.bar{margin:.6em 0}.grad{height:12px;border:1px solid #999;position:relative}
.grad .target{position:absolute;left:50%;top:-3px;bottom:-3px;width:2px;background:#0cc}
.ends{display:flex;justify-content:space-between;font-size:.85em;color:#555}
#run-title{font-weight:600;margin-bottom:.4em}#run-info td{padding:.1em .6em .1em 0}
"""

JS = r"""
(function(){
"use strict";
// ---------------------------------------------------------------- leaderboard
var table=document.getElementById("leaderboard");
var tbody=table.tBodies[0];
var filterBox=document.getElementById("lb-filter");
var selects=[].slice.call(document.querySelectorAll("select[data-field]"));
var count=document.getElementById("lb-count");
function cellValue(tr,i){var td=tr.cells[i];return td?td.getAttribute("data-v"):"";}
function sortBy(th){
  var i=th.cellIndex, num=th.getAttribute("data-type")==="num";
  var dir=th.classList.contains("asc")?-1:1;
  [].forEach.call(table.tHead.rows[0].cells,function(h){
    h.classList.remove("asc","desc");h.removeAttribute("aria-sort");});
  th.classList.add(dir>0?"asc":"desc");
  th.setAttribute("aria-sort",dir>0?"ascending":"descending");
  var rows=[].slice.call(tbody.rows);
  rows.forEach(function(r,k){r._k=k;});
  rows.sort(function(a,b){
    var x=cellValue(a,i),y=cellValue(b,i);
    if(x===""&&y==="")return a._k-b._k;
    if(x==="")return 1;
    if(y==="")return -1;  // empty cells last in both directions
    var c;
    if(num){c=parseFloat(x)-parseFloat(y);if(isNaN(c))c=0;}
    else{c=x.localeCompare(y,undefined,{numeric:true});}
    return c!==0?dir*c:a._k-b._k;
  });
  rows.forEach(function(r){tbody.appendChild(r);});
}
[].forEach.call(table.tHead.rows[0].cells,function(th){
  th.addEventListener("click",function(){sortBy(th);});
  th.addEventListener("keydown",function(ev){
    if(ev.key==="Enter"||ev.key===" "){ev.preventDefault();sortBy(th);}});
});
function applyFilter(){
  var words=filterBox.value.toLowerCase().split(/\s+/).filter(Boolean);
  var shown=0,total=tbody.rows.length;
  [].forEach.call(tbody.rows,function(tr){
    var text=tr.textContent.toLowerCase(), ok=words.every(function(w){
      return text.indexOf(w)>=0;});
    selects.forEach(function(s){
      if(s.value&&tr.getAttribute("data-"+s.getAttribute("data-field"))!==s.value)ok=false;});
    tr.style.display=ok?"":"none";
    if(ok)shown++;
  });
  count.textContent=shown+" of "+total+" lines";
}
filterBox.addEventListener("input",applyFilter);
selects.forEach(function(s){s.addEventListener("change",applyFilter);});
applyFilter();

// ---------------------------------------------------------------- viewer
var D=JSON.parse(document.getElementById("viewer-data").textContent);
var canvas=document.getElementById("traj-canvas"), ctx=canvas.getContext("2d");
var select=document.getElementById("run-select");
function uint8(b64){
  if(!b64)return null;
  var s=atob(b64), out=new Float64Array(s.length);
  for(var i=0;i<s.length;i++)out[i]=s.charCodeAt(i)/255;
  return out;
}
function int16(b64){
  if(!b64)return null;
  var s=atob(b64), n=s.length>>1, out=new Float64Array(n);
  for(var i=0;i<n;i++){var v=s.charCodeAt(2*i)|(s.charCodeAt(2*i+1)<<8);
    out[i]=v>=32768?v-65536:v;}
  return out;
}
function hex(h){return[parseInt(h.substr(1,2),16),parseInt(h.substr(3,2),16),
  parseInt(h.substr(5,2),16)];}
function cmap(stops){
  var c=stops.map(hex);
  return function(t){
    t=Math.max(0,Math.min(1,isFinite(t)?t:0))*(c.length-1);
    var i=Math.min(c.length-2,Math.floor(t)),f=t-i,a=c[i],b=c[i+1];
    return "rgb("+Math.round(a[0]+f*(b[0]-a[0]))+","+Math.round(a[1]+f*(b[1]-a[1]))+","+
      Math.round(a[2]+f*(b[2]-a[2]))+")";
  };
}
var speedColor=cmap(D.speed_cmap), doseColor=cmap(D.dose_cmap);
function gradient(el,stops){el.style.background="linear-gradient(to right,"+stops.join(",")+")";}
gradient(document.getElementById("speed-bar"),D.speed_cmap);
gradient(document.getElementById("dose-bar"),D.dose_cmap);
function bounds(run,map){
  if(map)return[0,0,map.w,map.h];
  var xy=int16(run.xy), x0=1e9,y0=1e9,x1=-1e9,y1=-1e9;
  if(!xy)return[0,0,1,1];
  for(var i=0;i<xy.length;i+=2){x0=Math.min(x0,xy[i]/100);x1=Math.max(x1,xy[i]/100);
    y0=Math.min(y0,xy[i+1]/100);y1=Math.max(y1,xy[i+1]/100);}
  return[x0-1,y0-1,x1+1,y1+1];
}
function draw(k){
  var run=D.runs[k]; if(!run)return;
  var map=D.maps[run.map]||null, b=bounds(run,map);
  var W=b[2]-b[0],H=b[3]-b[1],maxW=720,maxH=620,pad=8;
  var s=Math.min((maxW-2*pad)/W,(maxH-2*pad)/H);
  canvas.width=Math.round(W*s+2*pad);canvas.height=Math.round(H*s+2*pad);
  function X(x){return pad+(x-b[0])*s;}
  function Y(y){return pad+(b[3]-y)*s;}
  ctx.fillStyle="#ffffff";ctx.fillRect(0,0,canvas.width,canvas.height);
  var segs=0;
  if(map){
    ctx.fillStyle="#404040";
    map.rects.forEach(function(q){
      ctx.fillRect(X(q[0]),Y(q[3]),(q[2]-q[0])*s+0.5,(q[3]-q[1])*s+0.5);
    });
    var t=int16(map.targets), d=uint8(run.dose);
    if(t){
      ctx.lineWidth=Math.max(2,0.22*s);ctx.lineCap="butt";
      for(var j=0;j<map.n_targets;j++){
        ctx.strokeStyle=d?doseColor(d[j]):"#9e9e9e";
        ctx.beginPath();ctx.moveTo(X(t[4*j]/100),Y(t[4*j+1]/100));
        ctx.lineTo(X(t[4*j+2]/100),Y(t[4*j+3]/100));ctx.stroke();
      }
    }
  }
  if(run.wp){
    ctx.setLineDash([5,4]);ctx.strokeStyle="#8c8c8c";ctx.lineWidth=1.2;ctx.beginPath();
    run.wp.forEach(function(p,i){
      if(i)ctx.lineTo(X(p[0]),Y(p[1]));else ctx.moveTo(X(p[0]),Y(p[1]));});
    ctx.stroke();ctx.setLineDash([]);
  }
  var xy=int16(run.xy), v=uint8(run.v);
  if(xy){
    ctx.lineWidth=3;ctx.lineCap="round";
    for(var i=2;i<xy.length;i+=2){
      var c=v?speedColor(0.5*(v[i/2-1]+v[i/2])):D.colors[run.method];
      ctx.strokeStyle=c;ctx.beginPath();ctx.moveTo(X(xy[i-2]/100),Y(xy[i-1]/100));
      ctx.lineTo(X(xy[i]/100),Y(xy[i+1]/100));ctx.stroke();segs++;
    }
  }else{
    ctx.fillStyle="#555";ctx.font="16px sans-serif";
    ctx.fillText("this run stored no trajectory",pad+10,pad+24);
  }
  ctx.strokeStyle="#000";ctx.lineWidth=1;
  if(map&&map.start){ctx.fillStyle="#1f77b4";ctx.beginPath();
    ctx.arc(X(map.start[0]),Y(map.start[1]),6,0,2*Math.PI);ctx.fill();ctx.stroke();}
  if(map&&map.goal){ctx.fillStyle="#d62728";ctx.beginPath();
    ctx.arc(X(map.goal[0]),Y(map.goal[1]),6,0,2*Math.PI);ctx.fill();ctx.stroke();}
  canvas.setAttribute("data-run",String(k));
  canvas.setAttribute("data-segments",String(segs));
  document.getElementById("speed-lo").textContent=v?run.vlo.toFixed(2):"–";
  document.getElementById("speed-hi").textContent=v?run.vhi.toFixed(2):"no speeds stored";
  var title=document.getElementById("run-title");
  title.innerHTML="";
  var sw=document.createElement("span");sw.className="sw";sw.style.background=D.colors[run.method];
  title.appendChild(sw);title.appendChild(document.createTextNode(run.label));
  var info=document.getElementById("run-info");info.innerHTML="";
  run.info.forEach(function(kv){var tr=info.insertRow(),a=tr.insertCell(),b2=tr.insertCell();
    a.textContent=kv[0];b2.textContent=kv[1];});
}
select.addEventListener("change",function(){draw(+select.value);});
tbody.addEventListener("click",function(ev){
  var tr=ev.target.closest("tr"); if(!tr)return;
  for(var i=0;i<D.runs.length;i++){var r=D.runs[i];
    if(r.method===tr.getAttribute("data-method")&&r.map===tr.getAttribute("data-map")&&
       r.executor===(tr.getAttribute("data-executor")||"")){
      select.value=String(i);draw(i);
      document.getElementById("viewer").scrollIntoView({behavior:"smooth"});return;}}
});
var first=-1;  // an adaptive-speed run first: the one whose colours say most
for(var i=0;i<D.runs.length&&first<0;i++){var r=D.runs[i];
  if(r.xy&&r.success&&r.executor==="adaptive")first=i;}
for(i=0;i<D.runs.length&&first<0;i++){if(D.runs[i].xy&&D.runs[i].success)first=i;}
if(first<0)first=0;
if(D.runs.length){select.value=String(first);draw(first);}
window.reportViewer={draw:draw,data:D};
})();
"""
